"""``play --filter``: a student's own filter driven like the course's loop, beside the reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rrd
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, ROOT, slamviz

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


def play(student: Path, out: Path):
    return slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--filter", str(student), "--save", str(out))


def test_the_correct_example_follows_the_reference(tmp_path):
    out = tmp_path / "s.rrd"
    result = play(CORRECT, out)
    assert result.returncode == 0, result.stderr
    assert "follows the reference in batch update mode: no departure" in result.stdout
    errors = [r["Scalars:scalars"][0] for _, r in rrd.rows(out, "compare/state_error")]
    assert len(errors) == 59 and max(errors) < 1e-9
    last = rrd.tensor(rrd.rows(out, "compare/P_difference")[-1][1])
    assert np.abs(last).max() < 1e-9
    assert "P - reference P" in rrd.blueprint_views(out)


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
    line = next(l for l in result.stdout.splitlines() if "first departure" in l)
    assert "first departure at step 2 (line 3), in update: theta:" in line
    assert rrd.verify(out).returncode == 0  # saved either way
    errors = [r["Scalars:scalars"][0] for _, r in rrd.rows(out, "compare/state_error")]
    assert max(errors[:2]) < 1e-9 and errors[2] > 1e-3


def test_a_student_exception_is_reported_and_the_recording_kept(tmp_path):
    student = tmp_path / "crashes.py"
    student.write_text(CORRECT.read_text() + '''

_calls = []
_predict = predict


def predict(X, P, control, control_cov, k):
    _calls.append(1)
    if len(_calls) == 3:
        raise ZeroDivisionError("my own bug")
    return _predict(X, P, control, control_cov, k)
''')
    out = tmp_path / "c.rrd"
    result = play(student, out)
    assert result.returncode == 1
    assert "predict failed at step 5 (line 6): raised ZeroDivisionError: my own bug" in result.stdout
    assert "crashes.py" in result.stdout and 'raise ZeroDivisionError("my own bug")' in result.stdout
    assert "Traceback" not in result.stderr
    assert [s for s, _ in rrd.rows(out, "covariance/P")] == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("content, message", [
    ("def warp2pi(a): return a\n", "missing init_landmarks, predict, update"),
    ("import nonexistent_module\n", "importing it raised ModuleNotFoundError"),
])
def test_an_unusable_student_file_is_a_one_line_error(tmp_path, content, message):
    student = tmp_path / "bad.py"
    student.write_text(content)
    result = play(student, tmp_path / "x.rrd")
    assert result.returncode == 2 and message in result.stderr
    assert not (tmp_path / "x.rrd").exists()
