"""The smoother beside the EKF (``play --smoother isam2``): its marginals in the world frame, its
final estimate the batch optimum, and what the recording holds of it, read back."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, slamviz
from inprocess import one_line_error, run_cli
from rrd import blueprint_views, rows, strips, timeline_values

from slamviz.core.filters import FilterConfig
from slamviz.core.models import family_of
from slamviz.dataset import load

gtsam = pytest.importorskip("gtsam", reason="the smoother needs the optional gtsam package")

from slamviz.sinks.rerun.smoother import default_every  # noqa: E402
from slamviz.studies.batch import solve_batch  # noqa: E402
from slamviz.studies.smoother import Smoother  # noqa: E402


def smoothed(dataset, config):
    smoother = Smoother(dataset, config)
    for record in (dataset.first, *dataset.records):
        smoother.add(record)
    return smoother


def test_the_first_pose_marginal_is_the_prior_in_the_world_frame():
    """Landmarks seen once say nothing of the pose: after the first line the pose's marginal is
    the prior's diag(sigma^2) in world coordinates, at a heading where gtsam's own frame differs."""
    dataset = load(BUNDLED_DATA)
    config = FilterConfig(initial_pose=(1.0, 2.0, 1.0))
    smoother = Smoother(dataset, config)
    smoother.add(dataset.first)
    belief = smoother.pose()
    np.testing.assert_allclose(belief.mean, [1.0, 2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(belief.cov, np.diag(np.square(config.initial_pose_sigmas)), atol=1e-12)


@pytest.mark.parametrize("scenario", ["bundled", "loop-bearing"])
def test_after_relinearising_the_smoother_is_the_batch_optimum(tmp_path, scenario):
    if scenario == "bundled":
        dataset = load(BUNDLED_DATA)
    else:
        made = slamviz("simulate", "loop", "--sensor", "bearing", "--steps", "80", "-o", str(tmp_path / "b.txt"))
        assert made.returncode == 0, made.stderr
        dataset = load(tmp_path / "b.txt")
    config = FilterConfig(initial_pose_sigmas=family_of(dataset).pose_sigmas)
    final, iterations, converged = smoothed(dataset, config).relinearise()
    batch = solve_batch(dataset, config)
    assert converged and iterations >= 1 and sorted(final.landmarks) == sorted(batch.landmarks)
    np.testing.assert_allclose(final.poses, batch.poses, atol=1e-6)
    for j, l in batch.landmarks.items():
        np.testing.assert_allclose(final.landmarks[j], l, atol=1e-6)
        np.testing.assert_allclose(final.covariances[j], batch.covariances[j], rtol=1e-5, atol=1e-12)


def test_play_records_the_smoother_beside_the_ekf(tmp_path):
    out = tmp_path / "s.rrd"
    result = slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--smoother", "isam2",
                     "--smoother-every", "10", "--save", str(out))
    assert result.returncode == 0, result.stderr
    assert "smoother (ISAM2) relinearised to the batch optimum in" in result.stdout
    dataset = load(BUNDLED_DATA)
    steps = len(dataset.records) + 1
    # Its pose and sigmas at every step, the EKF's distance from it at every step.
    assert sorted(s for s, in timeline_values(out, "world/smoother/pose", ("step",))) == [*range(steps), steps - 1]
    sigmas = timeline_values(out, "metrics/pose_sigma/smoother", ("step", "Scalars:scalars"))
    assert len(sigmas) == steps
    np.testing.assert_allclose(sigmas[0][1], FilterConfig().initial_pose_sigmas[:2], rtol=1e-6)
    distances = sorted(timeline_values(out, "metrics/smoother/pose", ("step", "Scalars:scalars")))
    assert [s for s, _ in distances] == [*range(steps), steps - 1]  # and at the optimum, at the end
    said = float(result.stdout.split("the EKF ends ")[1].split(" m")[0])
    assert said in [pytest.approx(value[0], abs=5e-4) for s, value in distances if s == steps - 1]
    # Its whole path and map every 10 steps and at the last, where the last is the batch optimum.
    logged = rows(out, "world/smoother/trajectory")
    assert [s for s, _ in logged] == [*range(0, steps, 10), steps - 1, steps - 1]  # and the optimum, at the end
    rms = sorted(timeline_values(out, "metrics/smoother/landmarks", ("step", "Scalars:scalars")))
    assert [s for s, _ in rms] == [s for s, _ in logged]
    said = float(result.stdout.split("landmarks RMS ")[1].split(" m")[0])
    assert said == pytest.approx(rms[-1][1][0], abs=5e-4) and said > 0.05  # the EKF's map is off the optimum's
    batch = solve_batch(dataset, FilterConfig())
    np.testing.assert_allclose(strips(logged[-1][1])[0], batch.poses[:, :2], atol=1e-5)  # float32
    (_, landmarks), = [r for r in rows(out, "world/smoother/landmarks")][-1:]
    np.testing.assert_allclose(landmarks["Points2D:positions"], [batch.landmarks[j] for j in sorted(batch.landmarks)], atol=1e-5)
    views = blueprint_views(out)
    assert any(name.startswith("EKF - smoother (m)") and name.endswith("every 10 steps") for name in views)


def test_the_smoothers_cadence():
    assert default_every(61, 6) == 1 and default_every(100, 6) == 1 and default_every(10_300, 151) == 103
    assert default_every(800, 2000) == 80  # the marginals' budget, not the number of logs


@pytest.mark.parametrize("args, message", [
    (["--smoother-every", "5"], "--smoother-every sets the cadence of --smoother's map; add --smoother isam2"),
    (["--smoother", "isam2", "--substeps"], "the smoother takes a line of measurements as one update"),
    (["--smoother", "isam2", "--association", "nn"], "--smoother builds its graph from the data's landmark ids"),
    (["--smoother", "isam2", "--filter", "student.py"], "drop --update, --init-cross-cov"),
])
def test_what_the_smoother_refuses(capsys, tmp_path, args, message):
    (tmp_path / "student.py").write_text("")
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, "--save", tmp_path / "x.rrd", *[
        str(tmp_path / a) if a.endswith(".py") else a for a in args]), message)
    assert not (tmp_path / "x.rrd").exists()


def test_without_gtsam_the_smoother_is_refused_naming_the_extra(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "gtsam", None)
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, "--smoother", "isam2", "--save", tmp_path / "x.rrd"),
                   "pip install 'gtsam>=4.3'")
    assert not (tmp_path / "x.rrd").exists()


def test_a_bearing_only_run_with_barely_determined_landmarks_ends_in_words(tmp_path):
    """Landmarks a few rays start are barely determined at first: ISAM2's Cholesky stopped on them
    with a traceback (an attack found it); QR takes them, and the end says whether the final solve
    reached the optimum."""
    made = slamviz("simulate", "loop", "--sensor", "bearing", "--range", "8", "-o", str(tmp_path / "b.txt"))
    assert made.returncode == 0, made.stderr
    result = slamviz("play", str(tmp_path / "b.txt"), "--smoother", "isam2", "--save", str(tmp_path / "b.rrd"))
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    assert "relinearised to the batch optimum" in result.stdout or "did not converge" in result.stdout


def test_a_graph_gtsam_cannot_solve_is_one_line_naming_the_file(capsys, tmp_path):
    line = one_line_error(*run_cli(capsys, "compare", BUNDLED_DATA, "--pose-sigmas=1e6,1e6,10", "--save", tmp_path / "c.rrd"),
                          str(BUNDLED_DATA), "an indeterminate linear system near")
    assert "Symbol" not in line and not (tmp_path / "c.rrd").exists()
