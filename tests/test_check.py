"""``slamviz check``: a correct student file passes every check; each file with one bug fails the
check that names it (the entry, for a Jacobian) and nothing unrelated."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys

import pytest
from conftest import ROOT, slamviz

from slamviz.cli import check as check_cmd
from slamviz.errors import SlamvizError
from slamviz.teaching.check import check_student
from slamviz.teaching.student import load_student

# A correct filter in the course's shapes, dense matrices, one batch update.
CORRECT = """
import numpy as np


def warp2pi(angle_rad):
    return (angle_rad + np.pi) % (2 * np.pi) - np.pi


def init_landmarks(init_measure, init_measure_cov, init_pose, init_pose_cov):
    k = init_measure.shape[0] // 2
    x, y, theta = init_pose[:, 0]
    landmark = np.zeros((2 * k, 1))
    landmark_cov = np.zeros((2 * k, 2 * k))
    for i in range(k):
        beta, r = init_measure[2 * i, 0], init_measure[2 * i + 1, 0]
        c, s = np.cos(theta + beta), np.sin(theta + beta)
        landmark[2 * i:2 * i + 2, 0] = [x + r * c, y + r * s]
        L_p = np.array([[1.0, 0.0, -r * s], [0.0, 1.0, r * c]])
        L_z = np.array([[-r * s, c], [r * c, s]])
        landmark_cov[2 * i:2 * i + 2, 2 * i:2 * i + 2] = (
            L_p @ init_pose_cov @ L_p.T + L_z @ init_measure_cov @ L_z.T)
    return k, landmark, landmark_cov


def predict(X, P, control, control_cov, k):
    n = 3 + 2 * k
    d, alpha = control[0, 0], control[1, 0]
    theta = X[2, 0]
    c, s = np.cos(theta), np.sin(theta)
    X_pre = X.copy()
    X_pre[0:3, 0] = [X[0, 0] + d * c, X[1, 0] + d * s, warp2pi(theta + alpha)]
    G = np.eye(n)
    G[0, 2], G[1, 2] = -d * s, d * c
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_world = rot @ control_cov @ rot.T
    F = np.hstack([np.eye(3), np.zeros((3, 2 * k))])
    P_pre = G @ P @ G.T + F.T @ R_world @ F
    return X_pre, P_pre


def update(X_pre, P_pre, measure, measure_cov, k):
    n = 3 + 2 * k
    x, y, theta = X_pre[0:3, 0]
    H = np.zeros((2 * k, n))
    z_hat = np.zeros((2 * k, 1))
    for i in range(k):
        dx, dy = X_pre[3 + 2 * i, 0] - x, X_pre[4 + 2 * i, 0] - y
        q = dx ** 2 + dy ** 2
        sq = np.sqrt(q)
        z_hat[2 * i:2 * i + 2, 0] = [warp2pi(np.arctan2(dy, dx) - theta), sq]
        H[2 * i:2 * i + 2, 0:3] = [[dy / q, -dx / q, -1.0], [-dx / sq, -dy / sq, 0.0]]
        H[2 * i:2 * i + 2, 3 + 2 * i:5 + 2 * i] = [[-dy / q, dx / q], [dx / sq, dy / sq]]
    nu = measure - z_hat
    nu[0::2] = warp2pi(nu[0::2])
    S = H @ P_pre @ H.T + np.kron(np.eye(k), measure_cov)
    K = P_pre @ H.T @ np.linalg.inv(S)
    X = X_pre + K @ nu
    P = (np.eye(n) - K @ H) @ P_pre
    return X, P
"""

# The same update landmark by landmark, re-linearising after each: correct too.
SEQUENTIAL_UPDATE = """
def update(X_pre, P_pre, measure, measure_cov, k):
    n = 3 + 2 * k
    X, P = X_pre.copy(), P_pre.copy()
    for i in range(k):
        dx, dy = X[3 + 2 * i, 0] - X[0, 0], X[4 + 2 * i, 0] - X[1, 0]
        q = dx ** 2 + dy ** 2
        sq = np.sqrt(q)
        H = np.zeros((2, n))
        H[:, 0:3] = [[dy / q, -dx / q, -1.0], [-dx / sq, -dy / sq, 0.0]]
        H[:, 3 + 2 * i:5 + 2 * i] = [[-dy / q, dx / q], [dx / sq, dy / sq]]
        nu = measure[2 * i:2 * i + 2] - np.array([[np.arctan2(dy, dx) - X[2, 0]], [sq]])
        nu[0] = warp2pi(nu[0])
        S = H @ P @ H.T + measure_cov
        K = P @ H.T @ np.linalg.inv(S)
        X = X + K @ nu
        P = P - K @ S @ K.T
    return X, P


def measure_at(X, i):
    dx, dy = X[3 + 2 * i, 0] - X[0, 0], X[4 + 2 * i, 0] - X[1, 0]
    return np.array([[np.arctan2(dy, dx) - X[2, 0]], [np.hypot(dx, dy)]])
"""
SEQUENTIAL = CORRECT[: CORRECT.index("def update(")] + SEQUENTIAL_UPDATE

# (name, snippet of CORRECT, its replacement): each a single typical bug.
BUGS = {
    "bearing_theta_sign": ("[[dy / q, -dx / q, -1.0], [-dx / sq", "[[dy / q, -dx / q, 1.0], [-dx / sq"),
    "unwrapped_innovation": ("    nu[0::2] = warp2pi(nu[0::2])\n", ""),
    "noise_not_rotated": ("R_world = rot @ control_cov @ rot.T", "R_world = control_cov"),
    "predict_wrong_shape": ("    return X_pre, P_pre", "    return X_pre, P_pre[:, :-1]"),
    "update_raises": ("K = P_pre @ H.T @ np.linalg.inv(S)", "K = P_pre @ H.T @ np.linalg.inv(S[:, :-1])"),
    "asymmetric_predict": (
        "    P_pre = G @ P @ G.T + F.T @ R_world @ F\n",
        "    P_pre = P.copy()\n"
        "    P_pre[:3, :3] = G[:3, :3] @ P[:3, :3] @ G[:3, :3].T + R_world\n"
        "    P_pre[:3, 3:] = G[:3, :3] @ P[:3, 3:]\n",
    ),
    "stale_sequential_innovation": (  # in SEQUENTIAL_UPDATE: innovations all taken at X_pre
        "nu = measure[2 * i:2 * i + 2] - np.array([[np.arctan2(dy, dx) - X[2, 0]], [sq]])",
        "nu = measure[2 * i:2 * i + 2] - measure_at(X_pre, i)",
    ),
    "motion_jacobian_sign": ("G[0, 2], G[1, 2] = -d * s, d * c", "G[0, 2], G[1, 2] = d * s, d * c"),
    "sensor_jacobian_columns": (
        "L_z = np.array([[-r * s, c], [r * c, s]])",
        "L_z = np.array([[c, -r * s], [s, r * c]])",
    ),
    "scalar_only_warp": (
        "    return (angle_rad + np.pi) % (2 * np.pi) - np.pi\n",
        "    while angle_rad > np.pi:\n        angle_rad -= 2 * np.pi\n"
        "    while angle_rad < -np.pi:\n        angle_rad += 2 * np.pi\n    return angle_rad\n",
    ),
}


def student_file(tmp_path, bug: str | None = None, source: str = CORRECT):
    if bug is not None:
        old, new = BUGS[bug]
        assert source.count(old) == 1, bug
        source = source.replace(old, new)
    path = tmp_path / f"student_{bug or 'ok'}.py"
    path.write_text(source)
    return path


def run_check(capsys, *argv: str) -> tuple[int, str]:
    """The command module through its own parser, as the slamviz CLI registers it."""
    parser = argparse.ArgumentParser(prog="slamviz")
    check_cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(["check", *argv])
    code = args.handler(args)
    return code, capsys.readouterr().out


def failures(path) -> dict[tuple[str, str], str]:
    return {(f.function, f.check): f.message for f in check_student(load_student(path)) if not f.passed}


def test_correct_student_passes_every_check(tmp_path, capsys):
    code, out = run_check(capsys, str(student_file(tmp_path)))
    assert code == 0, out
    lines = out.splitlines()
    assert lines[-1].endswith(": all 22 checks passed")
    assert "FAIL" not in out
    assert (
        "predict:        ok    motion Jacobian G (inferred from P_pre[pose, map] = G P[pose, map]) matches finite differences"
        in lines
    )


def test_sequential_update_and_exact_cross_covariances_pass_too(tmp_path):
    source = SEQUENTIAL.replace(
        "    return k, landmark, landmark_cov\n",
        "    for i in range(k):\n"
        "        for j in range(k):\n"
        "            if i != j:\n"
        "                Li = lp(init_measure, init_pose, i)\n"
        "                Lj = lp(init_measure, init_pose, j)\n"
        "                landmark_cov[2 * i:2 * i + 2, 2 * j:2 * j + 2] = Li @ init_pose_cov @ Lj.T\n"
        "    return k, landmark, landmark_cov\n\n\n"
        "def lp(z, pose, i):\n"
        "    phi = pose[2, 0] + z[2 * i, 0]\n"
        "    r = z[2 * i + 1, 0]\n"
        "    return np.array([[1.0, 0.0, -r * np.sin(phi)], [0.0, 1.0, r * np.cos(phi)]])\n",
    )
    findings = check_student(load_student(student_file(tmp_path, source=source)))
    assert all(f.passed for f in findings), [f for f in findings if not f.passed]
    cross = next(f for f in findings if f.check == "cross-covariance")
    assert "exact" in cross.message


def test_wrong_sign_of_bearing_theta_derivative_is_named_and_nothing_else_fails(tmp_path, capsys):
    path = student_file(tmp_path, "bearing_theta_sign")
    assert list(failures(path)) == [("update", "measurement Jacobian H")]
    code, out = run_check(capsys, str(path))
    assert code == 1
    line = next(line for line in out.splitlines() if "FAIL" in line)
    for j in range(3):
        assert (
            f"H[{2 * j}, 2] = d(bearing of landmark {j})/d(theta) is +1.000, expected -1.000 (wrong sign)"
            in line
        )
    assert "hint: look at the pose part of your H row for the bearing" in out
    assert out.splitlines()[-1].endswith(": 1 of 22 checks failed")


def test_unwrapped_bearing_innovation(tmp_path):
    found = failures(student_file(tmp_path, "unwrapped_innovation"))
    assert list(found) == [("update", "bearing wrapping")]
    assert "the bearing innovation is not wrapped" in found["update", "bearing wrapping"]


def test_motion_noise_not_rotated(tmp_path):
    found = failures(student_file(tmp_path, "noise_not_rotated"))
    assert list(found) == [("predict", "motion noise")]
    assert "not rotated into the world frame" in found["predict", "motion noise"]


def test_predict_returning_P_of_the_wrong_shape(tmp_path, capsys):
    path = student_file(tmp_path, "predict_wrong_shape")
    found = failures(path)
    assert list(found) == [("predict", "call")]
    assert "return value 2 has shape (7, 6), expected (7, 7)" in found["predict", "call"]
    code, out = run_check(capsys, str(path))
    assert code == 1
    assert "hint: predict must return X_pre (3+2k, 1) and P_pre (3+2k, 3+2k)" in out
    assert sum(line.startswith("update:") for line in out.splitlines()) == 7  # update still checked


def test_update_that_raises_is_reported_with_the_students_traceback(tmp_path, capsys):
    path = student_file(tmp_path, "update_raises")
    [finding] = [f for f in check_student(load_student(path)) if not f.passed]
    assert (finding.function, finding.check) == ("update", "call")
    assert finding.message.startswith("raised LinAlgError")
    assert str(path) in finding.details and "np.linalg.inv(S[:, :-1])" in finding.details
    code, out = run_check(capsys, str(path))
    assert code == 1 and "LinAlgError" in out and "in update" in out


def test_asymmetric_P_from_a_forgotten_transpose_block(tmp_path):
    found = failures(student_file(tmp_path, "asymmetric_predict"))
    assert ("predict", "symmetric") in found
    assert set(found) <= {("predict", "symmetric"), ("predict", "positive semi-definite")}
    message = found["predict", "symmetric"]  # a pose-landmark entry and its mirror
    assert re.fullmatch(r"P_pre\[(\d), (\d)\] = cov\(.*\) is .* but P_pre\[\2, \1\] = cov.*", message)
    assert {int(c) < 3 for c in message[6:10].split(", ")} == {True, False}


def test_sequential_update_whose_innovations_ignore_the_earlier_corrections(tmp_path):
    found = failures(student_file(tmp_path, "stale_sequential_innovation", source=SEQUENTIAL))
    assert list(found) == [("update", "Kalman gain")]
    assert found["update", "Kalman gain"].startswith("K[")


def test_wrong_sign_in_the_motion_jacobian(tmp_path):
    found = failures(student_file(tmp_path, "motion_jacobian_sign"))
    assert list(found) == [("predict", "motion Jacobian G")]
    assert found["predict", "motion Jacobian G"].startswith("G[0, 2] = d(x')/d(theta) is ")
    assert "(wrong sign)" in found["predict", "motion Jacobian G"]


def test_swapped_columns_of_the_sensor_jacobian_in_init(tmp_path):
    found = failures(student_file(tmp_path, "sensor_jacobian_columns"))
    assert list(found) == [("init_landmarks", "Jacobian L_z")]
    assert "L_z[0, 0] = d(L0.x)/d(beta)" in found["init_landmarks", "Jacobian L_z"]


def test_warp2pi_that_only_takes_floats_fails_on_arrays_and_so_does_the_update_that_uses_it(tmp_path):
    path = student_file(tmp_path, "scalar_only_warp")
    found = {(f.function, f.check): f for f in check_student(load_student(path)) if not f.passed}
    assert list(found) == [("warp2pi", "call"), ("update", "call")]
    assert (
        "ValueError" in found["warp2pi", "call"].message
        and "(7, 1) column" in found["warp2pi", "call"].message
    )
    assert "in warp2pi" in found["update", "call"].details and "in update" in found["update", "call"].details


def test_json_is_one_object_with_every_finding(tmp_path, capsys):
    code, out = run_check(capsys, str(student_file(tmp_path, "noise_not_rotated")), "--json")
    assert code == 1
    report = json.loads(out)
    assert report["passed"] is False and report["checks"] == 22 and report["failed"] == 1
    [bad] = [f for f in report["findings"] if not f["passed"]]
    assert set(bad) == {"function", "check", "passed", "message", "hint", "details"}
    assert (bad["function"], bad["check"]) == ("predict", "motion noise")


def test_student_prints_stay_off_the_report(tmp_path, capsys):
    path = student_file(
        tmp_path, source=CORRECT.replace("    n = 3 + 2 * k\n", "    n = 3 + 2 * k\n    print('debug')\n")
    )
    code, out = run_check(capsys, str(path), "--json")
    assert code == 0 and json.loads(out)["passed"] is True


def test_a_file_that_cannot_be_loaded_is_a_user_error(tmp_path, capsys):
    broken = tmp_path / "broken.py"
    broken.write_text("import numpy as np\ndef warp2pi(a):\n    return a\n")
    with pytest.raises(SlamvizError, match="missing init_landmarks, predict, update"):
        run_check(capsys, str(broken))
    with pytest.raises(SlamvizError, match="no such file"):
        run_check(capsys, str(tmp_path / "absent.py"))


def _registered() -> bool:
    help_run = subprocess.run(
        [sys.executable, "-m", "slamviz", "check", "--help"], capture_output=True, cwd=ROOT
    )
    return help_run.returncode == 0


@pytest.mark.skipif(not _registered(), reason="`check` is not registered in slamviz.cli yet")
def test_the_real_command(tmp_path):
    assert slamviz("check", str(student_file(tmp_path))).returncode == 0
    assert slamviz("check", str(student_file(tmp_path, "bearing_theta_sign"))).returncode == 1
    missing = slamviz("check", str(tmp_path / "absent.py"))
    assert missing.returncode == 2 and missing.stderr.startswith("slamviz: ")
