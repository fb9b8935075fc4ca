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
from students import CORRECT, SEQUENTIAL, student_file

from slamviz.cli import check as check_cmd
from slamviz.errors import SlamvizError
from slamviz.teaching.check import SUITES, check_student

ALL_CHECKS = sum(len(suite.CHECKS) for suite in SUITES)  # every registered check, counted from the registry
from slamviz.teaching.student import load_student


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
    assert out.splitlines()[-1].endswith(f": {ALL_CHECKS - 1} of {ALL_CHECKS} checks passed, 1 failed")


def test_bearings_wrapped_nowhere_fail_at_a_heading_near_pi(tmp_path):
    found = failures(student_file(tmp_path, "unwrapped_bearing"))
    assert list(found) == [("update", "bearing wrapping")]
    message = found["update", "bearing wrapping"]
    assert message.startswith("at a heading of +3.00 rad, a measurement equal to the model's prediction moved")
    assert "neither the predicted bearing nor the innovation is wrapped" in message


def test_motion_noise_not_rotated(tmp_path):
    found = failures(student_file(tmp_path, "noise_not_rotated"))
    assert list(found) == [("predict", "motion noise")]
    assert "not rotated into the world frame" in found["predict", "motion noise"]


def test_predict_returning_P_of_the_wrong_shape(tmp_path, capsys):
    path = student_file(tmp_path, "predict_wrong_shape")
    found = failures(path)
    assert list(found) == [("predict", "call")]
    assert "return value 2 has shape (15, 14), expected (15, 15)" in found["predict", "call"]
    code, out = run_check(capsys, str(path))
    assert code == 1
    assert "hint: predict must return X_pre (3+2k, 1) and P_pre (3+2k, 3+2k)" in out
    assert sum(line.startswith("update:") for line in out.splitlines()) == 7  # update still checked
    assert out.splitlines()[-1].endswith(": 15 of 22 checks passed, 7 did not run (a call failed first)")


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
    match = re.fullmatch(r"P_pre\[(\d+), (\d+)\] = cov\(.*\) is .* but P_pre\[\2, \1\] = cov.*", message)
    assert match and {int(c) < 3 for c in match.groups()} == {True, False}


def test_sequential_update_whose_innovations_ignore_the_earlier_corrections(tmp_path):
    found = failures(student_file(tmp_path, "stale_sequential_innovation", source=SEQUENTIAL))
    assert list(found) == [("update", "Kalman gain")]
    assert found["update", "Kalman gain"].startswith("each landmark's innovation is taken at X_pre")
    assert "(stale estimates; K[" in found["update", "Kalman gain"]


def test_a_z_hat_taken_from_the_measurement_is_named_first_as_z_hat(tmp_path):
    findings = check_student(load_student(student_file(tmp_path, "z_hat_from_measurement")))
    failed = [f for f in findings if not f.passed]
    assert (failed[0].function, failed[0].check) == ("update", "predicted measurement")
    assert "the innovation z - z_hat is always zero" in failed[0].message
    h = next(f for f in failed if f.check == "measurement Jacobian H")
    assert h.message.startswith("cannot be inferred") and "+0.000" not in h.message


def test_wrong_sign_in_the_motion_jacobian(tmp_path):
    found = failures(student_file(tmp_path, "motion_jacobian_sign"))
    assert list(found) == [("predict", "motion Jacobian G")]
    assert found["predict", "motion Jacobian G"].startswith("G[0, 2] = d(x')/d(theta) is ")
    assert "(wrong sign)" in found["predict", "motion Jacobian G"]


def test_swapped_columns_of_the_sensor_jacobian_in_init(tmp_path):
    found = failures(student_file(tmp_path, "sensor_jacobian_columns"))
    assert list(found) == [("init_landmarks", "Jacobian L_z")]
    assert "L_z[0, 0] = d(L0.x)/d(beta)" in found["init_landmarks", "Jacobian L_z"]


def test_warp2pi_that_only_takes_floats_is_a_note_but_the_update_that_passes_it_arrays_fails(tmp_path):
    path = student_file(tmp_path, "scalar_only_warp")
    findings = check_student(load_student(path))
    found = {(f.function, f.check): f for f in findings if not f.passed}
    assert list(found) == [("update", "call")]  # warp2pi itself is right for one angle
    [note] = [f for f in findings if f.note]
    assert note.function == "warp2pi" and "accepts one angle at a time only" in note.message
    assert "(7, 1) column" in note.message and "ValueError" in note.message
    assert "in warp2pi" in found["update", "call"].details and "in update" in found["update", "call"].details


def test_json_is_one_object_with_every_finding_in_the_schema_of_a_class(tmp_path, capsys):
    code, out = run_check(capsys, str(student_file(tmp_path, "noise_not_rotated")), "--json")
    assert code == 1
    whole = json.loads(out)
    assert set(whole) == {"submissions", "verdicts", "passed"} and whole["verdicts"] == {"failed": 1}
    [report] = whole["submissions"]
    assert report["passed"] is False and report["checks"] == ALL_CHECKS and report["failed"] == 1
    assert report["checks_passed"] == ALL_CHECKS - 1 and report["not_run"] == 0
    [bad] = [f for f in report["findings"] if not f["passed"]]
    assert set(bad) == {"function", "check", "passed", "message", "hint", "details", "note"}
    assert (bad["function"], bad["check"]) == ("predict", "motion noise")


def test_student_prints_stay_off_the_report(tmp_path, capsys):
    path = student_file(
        tmp_path, source=CORRECT.replace("    n = 3 + 2 * k\n", "    n = 3 + 2 * k\n    print('debug')\n")
    )
    code, out = run_check(capsys, str(path), "--json")
    assert code == 0 and json.loads(out)["submissions"][0]["passed"] is True


def test_a_file_without_the_functions_fails_and_a_missing_file_is_a_user_error(tmp_path, capsys):
    broken = tmp_path / "broken.py"
    broken.write_text("import numpy as np\ndef warp2pi(a):\n    return a\n")
    code, out = run_check(capsys, str(broken))
    assert code == 1 and "import:         FAIL  import: it defines no init_landmarks, predict, update" in out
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


@pytest.mark.parametrize("value", ["1e26", "1e-320", "inf", "0"])
def test_a_time_limit_beyond_its_bounds_is_one_line_naming_them(tmp_path, value):
    result = slamviz("check", str(student_file(tmp_path)), "--timeout", value)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
    assert "expected seconds from 0.01 to 86400" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("suite", SUITES, ids=lambda suite: suite.FUNCTION)
def test_every_registered_suite_names_its_checks_and_yields_only_those(suite, tmp_path):
    """A suite is a module with FUNCTION, CHECKS, checks(student, setting) and notes(student,
    course); a correct student gets exactly its CHECKS, each passed, and no note (no special case
    in the registry: warp2pi's far-angle note is its own notes)."""
    from slamviz.core.models.sigmas import Sigmas
    from slamviz.teaching.check.probes import Setting

    assert suite.FUNCTION and suite.CHECKS and callable(suite.checks) and callable(suite.notes)
    student = load_student(student_file(tmp_path))
    try:
        found = list(suite.checks(student, Setting(Sigmas())))
        assert [f.check for f in found] == list(suite.CHECKS) and all(f.passed for f in found)
        assert list(suite.notes(student, Setting(Sigmas()))) == []
    finally:
        student.close()
