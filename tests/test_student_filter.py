"""``play --filter``: a student's own filter driven like the course's loop, beside the reference."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rrd
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, ROOT, slamviz
from students import student_file

CORRECT = ROOT / "examples" / "student_ekf.py"
BUGGY = ROOT / "examples" / "student_ekf_buggy.py"

SEQUENTIAL_UPDATE = '''

def update(X_pre, P_pre, measure, measure_cov, k):
    """One landmark after the other, re-linearising in between."""
    X, P = X_pre.copy(), P_pre.copy()
    n = 3 + 2 * k
    for i in range(k):
        x, y, theta = X[0:3, 0]
        dx, dy = X[3 + 2 * i, 0] - x, X[4 + 2 * i, 0] - y
        q = dx ** 2 + dy ** 2
        H = np.zeros((2, n))
        H[:, 0:3] = [[dy / q, -dx / q, -1.0], [-dx / np.sqrt(q), -dy / np.sqrt(q), 0.0]]
        H[:, 3 + 2 * i:5 + 2 * i] = [[-dy / q, dx / q], [dx / np.sqrt(q), dy / np.sqrt(q)]]
        z_hat = np.array([[warp2pi(np.arctan2(dy, dx) - theta)], [np.sqrt(q)]])
        nu = measure[2 * i:2 * i + 2] - z_hat
        nu[0, 0] = warp2pi(nu[0, 0])
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + measure_cov)
        X = X + K @ nu
        X[2, 0] = warp2pi(X[2, 0])
        P = (np.eye(n) - K @ H) @ P
    return X, P
'''


SIGNATURES = {"predict": "X, P, control, control_cov, k", "update": "X_pre, P_pre, measure, measure_cov, k"}


def wrapping(tmp_path: Path, function: str, before: str = "", after: str = "") -> Path:
    """The correct example with ``function`` wrapped: ``before`` runs first (``_calls`` counts the
    calls, this one included), then the example's function, then ``after`` (on its X and P)."""
    args = SIGNATURES[function]
    path = tmp_path / f"wrapped_{function}.py"
    path.write_text(CORRECT.read_text() + f"""

_calls = []
_{function} = {function}


def {function}({args}):
    _calls.append(1)
{before}    X, P = _{function}({args})
{after}    return X, P
""")
    return path


def play(student: Path, out: Path):
    return slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--filter", str(student), "--save", str(out))


def test_the_correct_example_follows_the_reference(tmp_path):
    out = tmp_path / "s.rrd"
    result = play(CORRECT, out)
    assert result.returncode == 0, result.stderr
    assert "follows the reference in batch update mode: no departure" in result.stdout
    for entity in ("compare/position_error", "compare/heading_error"):
        errors = [r["Scalars:scalars"][0] for _, r in rrd.rows(out, entity)]
        assert len(errors) == 59 and max(errors) < 1e-9
    last = rrd.tensor(rrd.rows(out, "compare/P_difference")[-1][1])
    assert np.abs(last).max() < 1e-9
    views = rrd.blueprint_views(out)
    assert views["P - reference P"] == "2D" and views["P - reference P (values)"] == "Tensor"  # drawn, and its numbers


def test_a_sequential_student_is_matched_in_sequential_mode(tmp_path):
    student = tmp_path / "sequential.py"
    student.write_text(CORRECT.read_text() + SEQUENTIAL_UPDATE)
    result = play(student, tmp_path / "s.rrd")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "follows the reference in sequential update mode" in result.stdout


def test_the_buggy_example_is_caught_at_its_first_update(tmp_path):
    out = tmp_path / "b.rrd"
    result = play(BUGGY, out)
    assert result.returncode == 1
    [line] = [l for l in result.stdout.splitlines() if "first departs" in l]  # predict is right
    assert "update first departs at step 2 (line 3): theta:" in line
    assert result.stdout.splitlines()[-1] == f"slamviz: the student's run of 59 steps departs in update; wrote {out}"
    assert rrd.verify(out).returncode == 0  # saved either way
    errors = [r["Scalars:scalars"][0] for _, r in rrd.rows(out, "compare/position_error")]
    assert max(errors[:2]) < 1e-9 and errors[2] > 1e-3
    heading = [r["Scalars:scalars"][0] for _, r in rrd.rows(out, "compare/heading_error")]
    assert max(heading[:2]) < 1e-9 and heading[2] > 1e-3  # the bug is theta's: radians on their own axis


def test_the_frame_holds_both_runs_and_the_reference_path_is_drawn(tmp_path):
    """The frame was fitted to the reference: the buggy student's landmarks and half of its path
    fell outside, and no reference path was drawn beside the student's."""
    out = tmp_path / "b.rrd"
    assert play(BUGGY, out).returncode == 1
    bounds = rrd.view_bounds(out)["History (all past steps)"]  # the layout sent at the end
    (x0, x1), (y0, y1) = bounds["x_range"], bounds["y_range"]
    reference = np.vstack([rrd.strips(row)[0] for _, row in rrd.rows(out, "world/reference/trajectory")])
    student = np.vstack([rrd.strips(row)[0] for _, row in rrd.rows(out, "world/robot/trajectory")])
    (_, estimates), = rrd.rows(out, "world/landmarks/estimates")[-1:]
    points = np.vstack([reference, student, estimates["Points2D:positions"]])
    assert (x0 < points[:, 0]).all() and (points[:, 0] < x1).all()
    assert (y0 < -points[:, 1]).all() and (-points[:, 1] < y1).all()  # y-up views
    assert len(reference) == 2 * 58  # a segment per step after the first


def test_a_student_exception_is_reported_and_the_recording_kept(tmp_path):
    student = wrapping(tmp_path, "predict", before='    if len(_calls) == 3:\n        raise ZeroDivisionError("my own bug")\n')
    out = tmp_path / "c.rrd"
    result = play(student, out)
    assert result.returncode == 1
    assert "the run stopped at step 5 (line 6), in predict: raised ZeroDivisionError: my own bug" in result.stdout
    assert "records processed" not in result.stdout and "landmark error" not in result.stdout
    assert result.stdout.splitlines()[-1] == f"slamviz: 5 of 59 steps recorded; wrote {out}"
    assert "wrapped_predict.py" in result.stdout and 'raise ZeroDivisionError("my own bug")' in result.stdout
    assert "Traceback" not in result.stderr
    assert [s for s, _ in rrd.rows(out, "covariance/P")] == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("content, code, message", [
    ("def warp2pi(a): return a\n", 1, "it defines no init_landmarks, predict, update"),
    ("import nonexistent_module\n", 2, "imports nonexistent_module, which is not installed here nor a file beside it: pip install nonexistent_module"),
    ("import sys\nsys.exit(0)\n", 1, "importing it raised SystemExit: sys.exit(0)"),
])
def test_an_unusable_student_file_is_one_line_and_nothing_recorded(tmp_path, content, code, message):
    student = tmp_path / "bad.py"
    student.write_text(content)
    result = play(student, tmp_path / "x.rrd")
    said = (result.stdout + result.stderr).strip().splitlines()
    assert result.returncode == code and message in said[0]
    assert code == 1 or len(said) == 1  # a student's failure carries its traceback below
    assert not (tmp_path / "x.rrd").exists()


def test_an_unwrapped_heading_is_not_a_departure(tmp_path):
    """The bundled run turns through 5.24 rad; a predict that leaves theta unwrapped is right."""
    result = play(student_file(tmp_path, "unwrapped_theta"), tmp_path / "u.rrd")
    assert result.returncode == 0, result.stdout
    assert "follows the reference in batch update mode" in result.stdout


def test_every_departing_function_is_named_at_its_own_first_step(tmp_path):
    student = student_file(tmp_path, "noise_not_rotated", source=student_file(tmp_path, "bearing_theta_sign").read_text())
    result = play(student, tmp_path / "d.rrd")
    assert result.returncode == 1
    departs = [l for l in result.stdout.splitlines() if "first departs" in l]
    # Step 1 turns by 0 from theta = 0, where the unrotated noise is right; update is judged on
    # the student's own input, so the predict's error does not make it depart, nor the reverse.
    assert "update first departs at step 2 (line 3)" in departs[0]
    assert "predict first departs at step 3 (line 4): P[x, y]" in departs[1]
    assert result.stdout.splitlines()[-1].startswith("slamviz: the student's run of 59 steps departs in update, predict")


def test_a_singular_student_covariance_is_a_verdict_with_a_recording(tmp_path):
    student = wrapping(tmp_path, "update", after="    P[3:, :] = P[:, 3:] = 0.0  # the landmarks forgotten: singular\n")
    out = tmp_path / "s.rrd"
    result = play(student, out)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "update first departs at step 2 (line 3)" in result.stdout
    assert rrd.verify(out).returncode == 0
    evaluation = rrd.rows(out, "evaluation")
    assert evaluation and "n/a" in str(evaluation[-1][1])


def test_student_prints_and_numpy_patches_touch_neither_stdout_nor_the_reference(tmp_path):
    student = student_file(tmp_path, "prints", source="import numpy as np\nnp.linalg.cholesky = None\n" + CORRECT.read_text().replace(
        "    n = 3 + 2 * k\n", "    n = 3 + 2 * k\n    print('RRF2 hello')\n", 1))
    result = subprocess.run([sys.executable, "-m", "slamviz", "play", str(BUNDLED_DATA), "--filter", str(student), "--stdout"],
                            capture_output=True)
    assert result.returncode == 0, result.stderr
    assert b"follows the reference in batch update mode" in result.stderr
    assert b"printed 58 lines (not shown)" in result.stderr  # 29 predicts, 29 updates (the first line initialises)
    rrd_file = tmp_path / "stdout.rrd"
    rrd_file.write_bytes(result.stdout)
    assert rrd.verify(rrd_file).returncode == 0


def test_a_student_call_that_never_returns_is_stopped_and_named(tmp_path):
    student = wrapping(tmp_path, "update", before="    while len(_calls) == 2:\n        pass\n")
    result = slamviz("play", str(BUNDLED_DATA), "--filter", str(student), "--save", str(tmp_path / "h.rrd"), "--timeout", "0.5")
    assert result.returncode == 1
    assert "the run stopped at step 4 (line 5), in update: the call did not return within 0.5 s (stopped)" in result.stdout


@pytest.mark.parametrize("body, says", [
    ("    import os\n    os._exit(0)\n", "the call ended the student's process (exit code 0: os._exit or a crash)"),
    ("    import sys\n    sys.exit(3)\n", "raised SystemExit: sys.exit(3)"),
    ("    X = X + np.nan\n", "return value 1 holds NaN or infinity"),
])
def test_a_student_exit_or_nan_in_update_stops_the_run_and_keeps_the_recording(tmp_path, body, says):
    student = wrapping(tmp_path, "update", after=body)
    out = tmp_path / "e.rrd"
    result = play(student, out)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"the run stopped at step 2 (line 3), in update: {says}" in result.stdout
    assert [s for s, _ in rrd.rows(out, "covariance/P")] == [0, 1]


def test_a_wrong_first_predict_does_not_make_a_right_batch_update_depart(tmp_path):
    """The update mode is chosen by the update alone: init and predict are the same in both."""
    student = tmp_path / "g.py"
    student.write_text(CORRECT.read_text().replace("G[1, 2] = d * c", "G[1, 2] = -d * c"))
    result = play(student, tmp_path / "g.rrd")
    departs = [l for l in result.stdout.splitlines() if "first departs" in l]
    assert len(departs) == 1 and "predict first departs at step 1 (line 2)" in departs[0]
    assert "in batch update mode" in departs[0]
