"""The batch optimum (gtsam) against the EKF: exact agreement where the problem has no redundancy
or no noise, Victoria Park end to end, and clean errors without gtsam."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from conftest import slamviz
from rrd import rows, timeline_values

from slamviz.core.filters import FilterConfig
from slamviz.core.models import relative_pose as odometry
from slamviz.dataset import load
from slamviz.errors import SlamvizError

gtsam = pytest.importorskip("gtsam", reason="the batch solution needs the optional gtsam package")

from slamviz.studies.batch import solve_batch  # noqa: E402
from slamviz.studies.compare import compare  # noqa: E402

ORIGIN = FilterConfig(initial_pose_sigmas=(1e-3, 1e-3, 1e-3))


def isam_text(deltas, sightings, landmarks, odometry_error=(0.0, 0.0, 0.0)) -> str:
    """An iSAM file of exact observations of ``landmarks``: ``sightings[k]`` lists the landmark
    ids seen from pose k (pose k+1 = pose k (+) deltas[k]); the odometry written is off by
    ``odometry_error`` at every step."""
    lines, pose = [], np.zeros(3)
    for k in range(len(deltas) + 1):
        for j in sightings.get(k, []):
            z = odometry.measure_point(pose, landmarks[j])
            lines.append(f"LANDMARK {k} {100 + j} {float(z[0])!r} {float(z[1])!r} 0.04 0.01 0.09")
        if k < len(deltas):
            d = deltas[k] + odometry_error
            lines.append(f"ODOMETRY {k} {k + 1} {float(d[0])!r} {float(d[1])!r} {float(d[2])!r} 0.0004 0 0 0.0001 0 0.00004")
            pose = odometry.compose(pose, deltas[k])
    return "\n".join(lines) + "\n"


@pytest.fixture
def world():
    rng = np.random.default_rng(4)
    deltas = [np.array([1.0, 0.0, 0.3]) + rng.normal(scale=[0.1, 0.02, 0.05]) for _ in range(12)]
    landmarks = rng.uniform(-4, 6, size=(5, 2))
    return deltas, landmarks


def test_with_each_landmark_seen_once_both_keep_dead_reckoning_and_first_sightings(tmp_path, world):
    """No redundancy: every factor can be satisfied exactly, so the optimum is dead reckoning
    plus the sightings, and the EKF never corrects: the two maps are one."""
    deltas, landmarks = world
    path = tmp_path / "once.txt"
    path.write_text(isam_text(deltas, {2: [0, 1], 5: [2], 9: [3, 4]}, landmarks, odometry_error=(0.05, -0.02, 0.01)))
    result = compare(load(path), ORIGIN)
    np.testing.assert_allclose(result.errors.truth, result.errors.estimates, atol=1e-6)
    np.testing.assert_allclose(result.batch.poses, result.ekf_poses, atol=1e-6)
    assert result.batch.error < 1e-9


def test_without_noise_both_recover_the_world(tmp_path, world):
    deltas, landmarks = world
    path = tmp_path / "exact.txt"
    path.write_text(isam_text(deltas, {0: [0, 1], 3: [0, 2], 6: [1, 2, 3], 9: [3, 4], 12: [0, 4]}, landmarks))
    data = load(path)
    batch = solve_batch(data, ORIGIN)
    for j in range(5):
        np.testing.assert_allclose(batch.landmarks[100 + j], landmarks[j], atol=1e-6)
    result = compare(data, ORIGIN)
    np.testing.assert_allclose(result.errors.estimates, landmarks[[0, 1, 2, 3, 4]], atol=1e-6)
    assert result.rms < 1e-6


def test_the_batch_factor_is_the_filters_measurement_model():
    """gtsam_unstable.DeltaFactor's error is odometry.measure_point(pose, l) - z."""
    import gtsam_unstable

    rng = np.random.default_rng(9)
    for _ in range(5):
        pose, landmark, z = rng.normal(size=3), rng.normal(scale=5, size=2), rng.normal(size=2)
        factor = gtsam_unstable.DeltaFactor(gtsam.symbol("x", 0), gtsam.symbol("l", 0), z,
                                            gtsam.noiseModel.Unit.Create(2))
        values = gtsam.Values()
        values.insert(gtsam.symbol("x", 0), gtsam.Pose2(*pose))
        values.insert(gtsam.symbol("l", 0), landmark)
        residual = odometry.measure_point(pose, landmark) - z
        assert factor.error(values) == pytest.approx(0.5 * residual @ residual, rel=1e-12)


def test_compare_command_reports_and_records_both_maps(tmp_path, world):
    deltas, landmarks = world
    path = tmp_path / "small.txt"
    sightings = {0: [0, 1], 3: [0, 2], 6: [1, 2, 3], 9: [3, 4], 12: [0, 4]}
    path.write_text(isam_text(deltas, sightings, landmarks, odometry_error=(0.02, 0.0, -0.01)))
    out = tmp_path / "small.rrd"
    result = slamviz("compare", str(path), "--json", "--save", str(out))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["poses"] == 13 and report["landmarks"] == 5
    assert report["landmark_rms_m"] > 1e-3 and report["batch_iterations"] >= 1  # biased odometry, closed loops
    (_, ekf), = rows(out, "world/ekf/landmarks")
    (_, batch), = rows(out, "world/batch/landmarks")
    difference = np.array(ekf["Points2D:positions"]) - np.array(batch["Points2D:positions"])
    assert np.sqrt(np.mean(np.sum(difference**2, axis=1))) == pytest.approx(report["landmark_rms_m"], abs=2e-6)  # float32 positions
    series = timeline_values(out, "metrics/pose_difference", ("pose", "Scalars:scalars"))
    assert [pose for pose, _ in series] == list(range(13))
    dx, dy, dtheta = report["final_pose_difference"]
    np.testing.assert_allclose(series[-1][1], [np.hypot(dx, dy), dtheta], rtol=1e-9)
    assert series[0][1][0] < 1e-6 < max(value[0] for _, value in series)  # the prior pins pose 0 only
    # The map reads as play's do: a metric grid with its numbers, and the table names the file only.
    (_, numbers), = rows(out, "world/grid/numbers")
    assert numbers["Points2D:labels"] and all(label.endswith(" m") for label in numbers["Points2D:labels"])
    (_, table), = rows(out, "comparison")
    assert f"\nsmall.txt: 13 poses" in table["TextDocument:text"][0] and str(tmp_path) not in table["TextDocument:text"][0]


def test_victoria_park_end_to_end(tmp_path):
    """The shipped dataset: its size, and the batch optimum's error 3092.06, which a separate
    script (its own parser, gtsam's growing-batch LM from a 1e-6 prior) also reached."""
    found = slamviz("fetch-path", "victoria-park")
    assert found.returncode == 0, found.stderr
    data = load(found.stdout.strip())
    assert data.k == 151 and data.controls == 6968
    assert sum(len(r.landmark_ids) for r in data.records if hasattr(r, "landmark_ids")) == 3640
    result = slamviz("compare", "victoria-park", "--json", "--save", str(tmp_path / "vp.rrd"))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["poses"] == 6969 and report["landmarks"] == 151 and report["jacobians"] == "current"
    assert report["batch_error"] == pytest.approx(3092.06, rel=1e-3)
    # First-estimate Jacobians keep the heading's uncertainty the plain EKF talks itself out of:
    # closer to the optimum and no longer overconfident against it (#28's goal: at most 3).
    fej = slamviz("compare", "victoria-park", "--jacobians", "first-estimate", "--json", "--save", str(tmp_path / "fej.rrd"))
    assert fej.returncode == 0, fej.stderr
    consistent = json.loads(fej.stdout)
    assert consistent["jacobians"] == "first-estimate" and consistent["batch_error"] == pytest.approx(report["batch_error"], rel=1e-12)
    assert consistent["mean_mahalanobis"] < 3 < report["mean_mahalanobis"]
    assert consistent["landmark_rms_m"] < report["landmark_rms_m"]


def test_without_gtsam_the_errors_say_how_to_install_it(monkeypatch):
    from slamviz.dataset import named as datasets
    from slamviz.studies import factors

    monkeypatch.setitem(sys.modules, "gtsam", None)  # import gtsam now raises ImportError
    with pytest.raises(SlamvizError, match=r"pip install 'gtsam>=4.3'"):
        factors.import_gtsam()
    monkeypatch.setattr(datasets.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(SlamvizError, match=r"victoria-park comes with the optional gtsam package"):
        datasets.dataset_path("victoria-park")
