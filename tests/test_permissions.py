"""Paths the user may not enter (#26 item 18): a folder with mode 000 on the way to an input or an
output is one line naming the path, exit 2, never a traceback, and nothing is written.

Root passes every permission check, so as root each command runs with the two capabilities that
let it (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH) dropped by util-linux's ``setpriv``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import BUNDLED_DATA, ROOT

DROP = ["setpriv", "--inh-caps=-dac_override,-dac_read_search",
        "--bounding-set=-dac_override,-dac_read_search", "--"]

# (arguments with LOCKED standing for a path inside the locked folder, the path the line names)
CASES = {
    "play's data": (["play", "LOCKED/d.txt", "--save", "x.rrd"], "LOCKED/d.txt: Permission denied"),
    "play --save": (["play", "DATA", "--save", "LOCKED/x.rrd"],
                    "LOCKED/x.rrd: cannot write there: Permission denied; nothing written"),
    "play --tum-out": (["play", "DATA", "--save", "x.rrd", "--tum-out", "LOCKED/t.txt"], "LOCKED/t.txt: Permission denied"),
    "eval --truth": (["eval", "DATA", "--truth", "LOCKED/t.txt"], "LOCKED/t.txt: Permission denied"),
    "check's file": (["check", "LOCKED/s.py"], "LOCKED/s.py: Permission denied"),
    "check's folder": (["check", "LOCKED"], "LOCKED: cannot read it (Permission denied)"),
    "check -o": (["check", "STUDENT", "-o", "LOCKED/r.json"],
                 "LOCKED/r.json: cannot write there: Permission denied; nothing written"),
    "simulate --truth-out": (["simulate", "course", "-o", "d.txt", "--truth-out", "LOCKED/t.txt"],
                             "LOCKED/t.txt: cannot write there: Permission denied; nothing written"),
    "snapshot's recording": (["snapshot", "LOCKED/x.rrd", "-o", "x.png"], "LOCKED/x.rrd: Permission denied"),
    "figures -o": (["figures", "RECORDING", "-o", "LOCKED/figs"], "LOCKED/figs: Permission denied"),
    "export-tum -o": (["export-tum", "DATA", "-o", "LOCKED/out"], "LOCKED/out: Permission denied"),
    "export-g2o's data": (["export-g2o", "LOCKED/d.txt", "-o", "x.g2o"], "LOCKED/d.txt: Permission denied"),
}


def run_denied(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run slamviz where permissions hold, whoever runs the tests."""
    prefix = []
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            pytest.skip("running as root, and util-linux's setpriv is not here to drop root's file permissions")
        prefix = DROP
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run([*prefix, sys.executable, "-m", "slamviz", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("recording") / "course.rrd"
    subprocess.run([sys.executable, "-m", "slamviz", "play", str(BUNDLED_DATA), "--save", str(path)],
                   check=True, capture_output=True)
    return path


@pytest.fixture
def locked(tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0)
    yield folder
    folder.chmod(0o755)


@pytest.mark.parametrize("case", CASES)
def test_a_locked_folder_on_the_way_is_one_line(tmp_path, locked, recording, case):
    args, said = CASES[case]
    student = ROOT / "examples" / "student_ekf.py"
    names = {"DATA": str(BUNDLED_DATA), "STUDENT": str(student), "RECORDING": str(recording)}
    args = [names.get(a, a.replace("LOCKED", "locked")) for a in args]
    before = sorted(p.name for p in tmp_path.iterdir())
    result = run_denied(args, tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.splitlines() == [f"slamviz: {said.replace('LOCKED', 'locked')}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written beside it either


def test_a_class_with_one_locked_submission_grades_the_rest_and_exits_2(tmp_path):
    student = ROOT / "examples" / "student_ekf.py"
    for name in ("alice", "bob"):
        (tmp_path / "class" / name).mkdir(parents=True)
        shutil.copy(student, tmp_path / "class" / name / "ekf_slam.py")
    (tmp_path / "class" / "bob").chmod(0)
    try:
        result = run_denied(["check", "class"], tmp_path)
    finally:
        (tmp_path / "class" / "bob").chmod(0o755)
    assert result.returncode == 2, result.stderr
    rows = {line.split()[0]: line.split()[1] for line in result.stdout.splitlines() if line.startswith("class/")}
    assert rows == {"class/alice/ekf_slam.py": "passed", "class/bob": "error"}
    assert "class/bob: cannot read it (Permission denied)" in result.stdout
