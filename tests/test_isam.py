"""iSAM-format files (Victoria Park's): a tiny file written here parses, runs and records;
every rejection is one FILE:LINE line with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import slamviz
from rrd import rows, strips

from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.models import relative_pose as odometry
from slamviz.core.models.relative_pose import RelativePose, RobotFramePoint
from slamviz.core.records import Measurement, Odometry
from slamviz.core.run import run_steps
from slamviz.dataset import load

# Pose ids skip the landmarks' ids, as in Victoria Park; pose 0 sees nothing; pose 1 sees two.
TINY = """\
ODOMETRY 0 1 1.0 0.0 0.1 0.01 0.001 0.002 0.02 0.003 0.005
LANDMARK 1 7 5.0 1.0 0.4 0.1 0.3
LANDMARK 1 8 4.0 -2.0 0.2 0 0.2

ODOMETRY 1 2 1.0 0.2 -0.05 0.0001 0 0 4e-06 0 4e-06
ODOMETRY 2 3 0.8 0.0 0.0 0.0001 0 0 4e-06 0 4e-06
LANDMARK 3 7 3.1 0.9 0.4 0 0.4
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.txt"
    path.write_text(TINY)
    return path


def test_a_tiny_isam_file_parses_into_odometry_and_grouped_points(tiny):
    data = load(tiny)
    assert data.format == "isam" and data.k == 2
    assert data.first.landmark_ids == () and data.first.z.shape == (0, 2)
    kinds = [type(r) for r in data.records]
    assert kinds == [Odometry, Measurement, Odometry, Odometry, Measurement]
    first = data.records[0]
    np.testing.assert_array_equal(first.delta, [1.0, 0.0, 0.1])
    # c11 c12 c13 c22 c23 c33: the upper triangle row by row, mirrored.
    np.testing.assert_array_equal(first.cov, [[0.01, 0.001, 0.002], [0.001, 0.02, 0.003], [0.002, 0.003, 0.005]])
    seen = data.records[1]
    assert seen.landmark_ids == (7, 8) and seen.line == 2
    np.testing.assert_array_equal(seen.z, [[5.0, 1.0], [4.0, -2.0]])
    np.testing.assert_array_equal(seen.cov[0], [[0.4, 0.1], [0.1, 0.3]])
    assert data.records[4].landmark_ids == (7,) and data.records[4].line == 7


def test_the_dataset_chooses_the_relative_pose_models_and_the_filter_runs(tiny):
    data = load(tiny)
    engine = filter_for(data, FilterConfig(initial_pose_sigmas=(1e-3, 1e-3, 1e-3)))
    assert isinstance(engine.models.motion, RelativePose) and isinstance(engine.models.measurement, RobotFramePoint)
    engine.initialise(data.first)
    engine.predict(data.records[0])
    np.testing.assert_allclose(engine.x, [1.0, 0.0, 0.1], atol=1e-15)
    engine.update(data.records[1])
    np.testing.assert_allclose(engine.landmark_means()[0], odometry.inverse_point(engine.x[:3], [5.0, 1.0]), atol=1e-12)
    for record in data.records[2:]:
        engine.update(record) if isinstance(record, Measurement) else engine.predict(record)
    assert engine.landmark_ids == (7, 8)
    P = engine.P
    assert np.linalg.eigvalsh(P).min() > 0


def test_play_records_an_isam_file_with_its_dead_reckoning(tiny, tmp_path):
    out = tmp_path / "tiny.rrd"
    result = slamviz("play", str(tiny), "--save", str(out))
    assert result.returncode == 0, result.stderr
    (_, dead), = rows(out, "world/robot/dead_reckoning")
    path = strips(dead)[0]
    pose = np.zeros(3)
    expected = [pose[:2]]
    for delta in ([1.0, 0.0, 0.1], [1.0, 0.2, -0.05], [0.8, 0.0, 0.0]):
        pose = odometry.compose(pose, delta)
        expected.append(pose[:2])
    np.testing.assert_allclose(path, expected, atol=1e-6)
    labels = [row for step, row in rows(out, "world/landmarks/names") if step == 5]
    assert labels[0]["Points2D:labels"] == ["L7", "L8"]
    log = [row["TextLog:text"][0] for _, row in rows(out, "log")]
    assert log[0].startswith("step 0 init (line 0): initialised no landmarks")
    assert any("move (1.000, 0.200) m in the robot frame" in text for text in log)
    narration = " ".join(row["TextDocument:text"][0] for _, row in rows(out, "narration"))
    assert "saw no landmark" in narration
    assert "innovation x " in narration and "(robot frame)" in narration


def test_eval_of_an_isam_file_starts_at_the_origin_and_names_the_landmarks(tiny):
    result = slamviz("eval", str(tiny), "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["landmark_ids"] == [7, 8] and len(out["final_state"]) == 7
    np.testing.assert_allclose(out["initial_covariance"], np.diag([1e-6, 1e-6, 1e-6]))  # ORIGIN_SIGMAS
    engine = filter_for(load(tiny), FilterConfig(initial_pose_sigmas=(1e-3, 1e-3, 1e-3)))
    for step in run_steps(engine, load(tiny)):
        pass
    np.testing.assert_allclose(out["final_state"], engine.x, rtol=1e-12)


BAD = [
    ("ODOMETRY 0 1 1 0 0 1 0 0 1 0\n", "bad.txt:1: expected 11 fields after ODOMETRY, found 10"),
    ("LANDMARK 0 5 1 2 0.4 0 0.4 9\n", "bad.txt:1: expected 7 fields after LANDMARK, found 8"),
    ("ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\nVERTEX2 1 0 0 0\n", "bad.txt:2: expected ODOMETRY or LANDMARK, found 'VERTEX2'"),
    ("ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\nODOMETRY 0 2 1 0 0 1 0 0 1 0 1\n",
     "bad.txt:2: expected pose 1 (the current pose) in field 2, found 0"),
    ("ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\nODOMETRY 1 0 1 0 0 1 0 0 1 0 1\n",
     "bad.txt:2: expected a new pose in field 3, found pose 0 again"),
    ("ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\nLANDMARK 0 5 1 2 0.4 0 0.4\n",
     "bad.txt:2: expected pose 1 (the current pose) in field 2, found 0"),
    ("LANDMARK 0 5 1 2 0.4 0 0.4\nLANDMARK 0 5 1 2 0.4 0 0.4\n",
     "bad.txt:2: expected one observation of landmark 5 per pose, found two"),
    ("ODOMETRY 0 1 1 0 0 0.0001 0 0 -4e-06 0 4e-06\n",
     "bad.txt:1: expected a positive definite covariance, found [0.0001, 0.0, 0.0, -4e-06, 0.0, 4e-06]"),
    ("LANDMARK 0 -5 1 2 0.4 0 0.4\n", "bad.txt:1: expected a whole number >= 0, found '-5' (field 3)"),
    ("LANDMARK 0 \u00b2 1 2 0.4 0 0.4\n", "bad.txt:1: expected a whole number >= 0, found '\\xb2' (field 3)"),  # superscript 2, escaped
    ("LANDMARK 0 5 1 nan 0.4 0 0.4\n", "bad.txt:1: expected finite numbers, found 'nan' (field 5)"),
]


@pytest.mark.parametrize("content, message", BAD, ids=[m.split(": ", 1)[1][:40] for _, m in BAD])
def test_bad_isam_input_gives_one_line_and_exit_2(tmp_path, content, message):
    (tmp_path / "bad.txt").write_text(content)
    result = slamviz("eval", "bad.txt", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr == f"slamviz: {message}\n"


def test_truth_and_student_filters_are_refused_for_isam_files(tiny):
    truth = slamviz("eval", str(tiny), "--truth", "1,2;3,4")
    assert truth.returncode == 2 and "iSAM files do not have" in truth.stderr
    student = slamviz("play", str(tiny), "--filter", "student.py", "--save", "x.rrd")
    assert student.returncode == 2 and "course-format data" in student.stderr


def test_sweep_refuses_a_dataset_whose_kept_states_would_not_fit(tmp_path):
    """1000 landmarks over 600 steps: each run would keep 600 P's of 2003 x 2003, ~19 GiB."""
    lines = [f"LANDMARK 0 {5000 + j} {1 + j % 30} {j // 30} 0.4 0 0.4" for j in range(1000)]
    lines += [f"ODOMETRY {k} {k + 1} 0.1 0 0 0.0001 0 0 4e-06 0 4e-06" for k in range(600)]
    (tmp_path / "big.txt").write_text("\n".join(lines) + "\n")
    result = slamviz("sweep", "big.txt", "--param", "update=sequential,batch", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith("slamviz: sweep: big.txt is too big to sweep: every run keeps P at every step, 36 GiB")


def test_compare_refuses_data_without_landmark_ids(tmp_path):
    made = slamviz("simulate", "course", "--hide-ids", "-o", "scans.txt", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    result = slamviz("compare", "scans.txt", "--json", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr == "slamviz: compare: scans.txt has no landmark ids: the batch solution and the EKF are matched by them\n"


def test_compare_refuses_a_file_with_no_landmarks(tmp_path):
    (tmp_path / "odo.txt").write_text("ODOMETRY 0 1 1 0 0 1 0 0 1 0 1\nODOMETRY 1 2 1 0 0 1 0 0 1 0 1\n")
    result = slamviz("compare", "odo.txt", "--json", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr == "slamviz: compare: odo.txt has no landmark sightings: there is no map to compare\n"


def test_a_run_that_ends_on_odometry_still_logs_the_last_ellipses(tiny, tmp_path):
    """The cadence promises every landmark's ellipse at the last step, whatever that step is."""
    ends_moving = tmp_path / "moving.txt"
    ends_moving.write_text(TINY + "ODOMETRY 3 4 0.5 0 0 0.0001 0 0 4e-06 0 4e-06\n")
    out = tmp_path / "moving.rrd"
    result = slamviz("play", str(ends_moving), "--save", str(out), "--ellipses-every", "5")
    assert result.returncode == 0, result.stderr
    assert [step for step, _ in rows(out, "world/landmarks/covariance/current")] == [0, 6]  # 2 updates: none on the cadence


def test_sweeping_a_noise_sigma_of_an_isam_file_is_refused(tiny):
    result = slamviz("sweep", str(tiny), "--study", "sigmas")
    assert result.returncode == 2
    assert "gives the noise on each of its lines, so sigma_alpha, sigma_beta, sigma_r, sigma_x, sigma_y would change nothing" in result.stderr
