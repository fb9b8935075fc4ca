"""``--python``: a student's code under the course's own interpreter (numpy 1.26 in a venv of its
own, outside slamviz's environment), arrays crossing in a form both numpy versions read."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import slamviz
from students import student_file

from slamviz.teaching.check import SUITES

NUMPY1 = "numpy==1.26.4"


@pytest.fixture(scope="module")
def course_python(tmp_path_factory) -> str:
    """A venv with numpy 1.26 and nothing of slamviz's; skipped where it cannot be made."""
    if sys.version_info >= (3, 13):
        pytest.skip(f"{NUMPY1} has no wheel for Python {sys.version_info.major}.{sys.version_info.minor}")
    venv = tmp_path_factory.mktemp("course") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, capture_output=True)
    python = str(venv / "bin" / "python")
    install = subprocess.run([python, "-m", "pip", "install", "-q", NUMPY1], capture_output=True, text=True)
    if install.returncode != 0:
        pytest.skip(f"{NUMPY1} could not be installed here: {install.stderr.strip().splitlines()[-1:]}")
    return python


def test_a_numpy1_only_correct_student_passes_under_the_course_python(tmp_path, course_python):
    version = subprocess.run([course_python, "-c", "import numpy; print(numpy.__version__)"],
                             capture_output=True, text=True, check=True).stdout.strip()
    assert version == "1.26.4"
    path = student_file(tmp_path, "numpy1_scalar")  # float(X[2]): fine in numpy 1, an error in numpy 2
    here = json.loads(slamviz("check", str(path), "--json").stdout)["submissions"][0]
    assert here["verdict"] == "failed" and here["failing_functions"] == ["predict"]
    there = slamviz("check", str(path), "--json", "--python", course_python)
    assert there.returncode == 0, there.stderr
    [report] = json.loads(there.stdout)["submissions"]
    assert report["verdict"] == "passed" and report["checks_passed"] == sum(len(suite.CHECKS) for suite in SUITES)


def test_a_buggy_student_fails_the_same_under_either_python(tmp_path, course_python):
    path = student_file(tmp_path, "noise_not_rotated")
    here, there = (json.loads(slamviz("check", str(path), "--json", *extra).stdout)["submissions"][0]
                   for extra in ((), ("--python", course_python)))
    assert here["findings"] == there["findings"] and here["verdict"] == "failed"


def test_an_interpreter_that_is_not_there_is_one_line(tmp_path):
    result = slamviz("check", str(student_file(tmp_path)), "--python", str(tmp_path / "no-python"))
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
    assert "expected a Python interpreter" in result.stderr
