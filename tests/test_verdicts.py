"""Verdicts students can trust: habits that are right in the course's setting pass (with a note
naming what differs), bugs that used to be missed are named, and a student's process cannot
touch slamviz's (exits, hangs, prints, monkeypatching, missing packages)."""

from __future__ import annotations

import pytest
from students import CORRECT, student_file
from test_check import run_check

from slamviz.errors import SlamvizError
from slamviz.teaching.check import check_student
from slamviz.teaching.grading import check_names
from slamviz.teaching.student import StudentFailure, load_student


def findings(path, timeout: float = 5.0):
    with load_student(path, timeout) as student:
        return check_student(student)


@pytest.mark.parametrize(
    "habit, function, says",
    [
        ("hardcoded_k6", "init_landmarks", "with k = 3 landmarks (the course's data has 6), it raised ValueError"),
        ("diagonal_combination", "init_landmarks", "uses only the diagonals of init_pose_cov and init_measure_cov"),
        ("one_angle_warp", "warp2pi", "warp2pi accepts one angle at a time only"),
        (  # beta_hat wrapped, as the write-up does, the innovation not
            "unwrapped_innovation",
            "update",
            "with measured bearings near +-pi (the course's data measures at most 2.89 rad), bearing wrapping: "
            "stepping a measured bearing 0.04 rad across +-pi changed your result far more",
        ),
    ],
)
def test_a_habit_right_for_the_course_passes_with_a_note_naming_what_differs(tmp_path, habit, function, says):
    found = findings(student_file(tmp_path, habit))
    assert all(f.passed for f in found), [f for f in found if not f.passed]
    [note] = [f for f in found if f.note]
    assert note.function == function and says in note.message
    assert "exact for the course" in note.message


def test_the_diagonal_habit_is_no_longer_a_wrong_sign(tmp_path):
    found = findings(student_file(tmp_path, "diagonal_combination"))
    assert not any("wrong sign" in f.message for f in found)


def test_a_wrong_jacobian_column_sign_that_diagonal_noise_hides_is_a_note_naming_the_column(tmp_path):
    source = CORRECT.replace(
        "L_p = np.array([[1.0, 0.0, -r * s], [0.0, 1.0, r * c]])",
        "L_p = np.array([[1.0, 0.0, r * s], [0.0, 1.0, -r * c]])",
    )
    found = findings(student_file(tmp_path, source=source))
    assert all(f.passed for f in found)
    [note] = [f for f in found if f.note]
    assert "L_p's column for theta has the wrong sign" in note.message


def test_a_correct_student_has_no_note_and_every_check_of_the_grade(tmp_path):
    found = findings(student_file(tmp_path))
    assert all(f.passed and not f.note for f in found)
    assert [(f.function, f.check) for f in found] == check_names()


def test_h_linearised_at_the_measurement_is_named_and_nothing_downstream_fails(tmp_path):
    failed = [f for f in findings(student_file(tmp_path, "h_at_measurement")) if not f.passed]
    assert [(f.function, f.check) for f in failed] == [("update", "measurement Jacobian H")]
    assert "H is evaluated at the landmark position the measurement gives" in failed[0].message


def test_noise_variances_added_to_the_predicted_measurement_are_named(tmp_path):
    failed = [f for f in findings(student_file(tmp_path, "z_hat_plus_variances")) if not f.passed]
    assert [(f.function, f.check) for f in failed] == [("update", "predicted measurement")]
    assert failed[0].message.startswith("z_hat adds measure_cov's variances (sigma_beta^2, sigma_r^2)")


def test_numpy1_scalar_conversion_gets_the_line_and_the_fix(tmp_path):
    [failed] = [f for f in findings(student_file(tmp_path, "numpy1_scalar")) if not f.passed]
    assert (failed.function, failed.check) == ("predict", "call")
    assert "theta = float(X[2])" in failed.hint and "x[0, 0]" in failed.hint
    assert f"{tmp_path.name}" not in failed.hint  # the file's name, not its folder
    assert "student_numpy1_scalar.py:" in failed.hint


def test_prints_are_captured_apart_from_the_report(tmp_path, capsys):
    code, out = run_check(capsys, str(student_file(tmp_path, "prints")))
    assert code == 0
    report, _, printed = out.partition("printed ")
    assert "update with" not in report
    # update calls: k = 6: 1 + 24 (H) + 2 (heading) + 1 + 24 (K) = 52, in the course's setting and with
    # correlated noise; k = 3: 28; bearings near pi: 52 - 2 + 6 (two landmarks stepped thrice) = 56
    assert printed.startswith("188 lines while it was checked")
    assert "  | update with 6 landmarks" in printed


def test_a_helper_module_beside_the_submission_is_importable_from_any_folder(tmp_path, monkeypatch):
    folder = tmp_path / "alice"
    folder.mkdir()
    (folder / "ekf_helpers.py").write_text(
        "import numpy as np\n\ndef wrap(a):\n    return (a + np.pi) % (2 * np.pi) - np.pi\n"
    )
    source = "from ekf_helpers import wrap\n" + CORRECT.replace(
        "    return (angle_rad + np.pi) % (2 * np.pi) - np.pi\n", "    return wrap(angle_rad)\n"
    )
    (folder / "ekf_slam.py").write_text(source)
    monkeypatch.chdir(tmp_path)
    assert all(f.passed for f in findings(folder / "ekf_slam.py"))


def test_a_missing_package_is_one_line_naming_the_install(tmp_path, capsys):
    path = student_file(tmp_path, source="import matplotlib_is_not_here.pyplot as plt\n" + CORRECT)
    with pytest.raises(SlamvizError) as error:
        run_check(capsys, str(path))
    assert "imports matplotlib_is_not_here, which is not installed here" in str(error.value)
    assert str(error.value).endswith("pip install matplotlib_is_not_here")
    assert "\n" not in str(error.value) and error.value.exit_code == 2


@pytest.mark.parametrize(
    "body, says",
    [
        ("    import sys\n    sys.exit(3)\n", "raised SystemExit: sys.exit(3)"),
        ("    import os\n    os._exit(0)\n", "ended the student's process (exit code 0"),
        ("    class Stop(BaseException):\n        pass\n    raise Stop('mine')\n", "raised Stop: mine"),
        ("    while True:\n        pass\n", "did not return within 0.5 s (stopped)"),
    ],
)
def test_exits_hangs_and_base_exceptions_are_the_students_failures(tmp_path, body, says):
    source = CORRECT.replace(
        "def predict(X, P, control, control_cov, k):\n", "def predict(X, P, control, control_cov, k):\n" + body
    )
    found = findings(student_file(tmp_path, source=source), timeout=0.5)
    failed = [f for f in found if not f.passed]
    assert [f.function for f in failed] == ["predict"] and says in failed[0].message
    assert {f.function for f in found if f.passed} >= {"warp2pi", "init_landmarks", "update"}  # the others still ran


def test_a_student_that_monkeypatches_numpy_only_patches_its_own_process(tmp_path):
    import numpy as np

    source = "import numpy as np\nnp.linalg.cholesky = None\nnp.linalg.inv = np.linalg.pinv\n" + CORRECT
    assert all(f.passed for f in findings(student_file(tmp_path, source=source)))
    assert callable(np.linalg.cholesky)


def test_an_import_that_never_finishes_is_stopped(tmp_path):
    path = student_file(tmp_path, source="while True:\n    pass\n" + CORRECT)
    with pytest.raises(StudentFailure, match=r"importing the file did not return within 1 s"):
        load_student(path, timeout=0.25)


def test_an_init_without_the_pose_term_fails_its_jacobian_only_and_says_it_was_never_formed(tmp_path):
    """No inferred-Jacobian entries ("L_p[0, 0] is +0.000") for an L_p the student never wrote."""
    failed = [f for f in findings(student_file(tmp_path, "landmark_cov_without_pose")) if not f.passed]
    assert [(f.function, f.check) for f in failed] == [("init_landmarks", "Jacobian L_p")]
    assert failed[0].message == "landmark_cov does not change with init_pose_cov: it holds no L_p P_pose L_p^T term"


def test_a_constant_landmark_covariance_is_named_not_read_as_jacobians(tmp_path):
    """np.eye(2) per landmark once read as "L_p[1, 0] = d(L0.y)/d(x) is +10.000"."""
    failed = [f for f in findings(student_file(tmp_path, "constant_landmark_cov")) if not f.passed]
    assert [f.check for f in failed if f.function == "init_landmarks"] == [
        "Jacobian L_p", "Jacobian L_z", "landmark covariance"]
    assert all("[1, 0]" not in f.message and "+10.000" not in f.message for f in failed)
    assert failed[0].message.endswith("(with no pose or sensor noise landmark 0's block is still [[1.0, 0.0], [0.0, 1.0]])")


def test_a_constant_added_to_the_right_covariance_is_the_one_finding(tmp_path):
    failed = [f for f in findings(student_file(tmp_path, "landmark_cov_plus_constant")) if not f.passed]
    assert [(f.function, f.check) for f in failed] == [("init_landmarks", "landmark covariance")]
    assert failed[0].message.startswith("adds a constant to each landmark's block")
    assert "[[0.01, 0.0], [0.0, 0.01]]" in failed[0].message


def test_a_warp2pi_that_subtracts_2pi_once_is_a_note_for_far_angles(tmp_path):
    source = CORRECT.replace(
        "    return (angle_rad + np.pi) % (2 * np.pi) - np.pi\n",
        "    if angle_rad > np.pi:\n        angle_rad -= 2 * np.pi\n    elif angle_rad < -np.pi:\n"
        "        angle_rad += 2 * np.pi\n    return angle_rad\n",
    ).replace("    nu[0::2] = warp2pi(nu[0::2])\n", "    for i in range(k):\n        nu[2 * i, 0] = warp2pi(nu[2 * i, 0])\n")
    found = findings(student_file(tmp_path, source=source))
    assert all(f.passed for f in found)
    notes = [f.message for f in found if f.note]
    assert notes[0].startswith("warp2pi wraps only angles near [-pi, pi] (warp2pi(10) is +3.7168, expected -2.5664")
