"""Every command under the outputs that fail (#26 "done when"): stdout closed (``>&-``), stdout on
a full device (``> /dev/full``) and every file limited to a few bytes (RLIMIT_FSIZE). Each ends
within its bound with at most one line on stderr, never a traceback, and no file left half-written.
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import BUNDLED_DATA, ROOT

BOUND_S = 150  # far beyond any of these runs (a few seconds each): past it, the command hung
LIMIT_BYTES = 200  # below every output's size: each write past it fails with EFBIG
STUDENT = ROOT / "examples" / "student_ekf.py"

COMMANDS = {
    "play --save": ["play", "DATA", "--save", "OUT/x.rrd"],
    "play --stdout": ["play", "DATA", "--stdout"],
    "eval --json": ["eval", "DATA", "--json"],
    "eval --tum-out": ["eval", "DATA", "--tum-out", "OUT/t.txt"],
    "check": ["check", str(STUDENT)],
    "check -o": ["check", str(STUDENT), "--format", "gradescope", "-o", "OUT/results.json"],
    "sweep": ["sweep", "DATA", "--param", "sigma_x=0.1,0.2", "--workers", "1", "--save", "OUT/s.rrd"],
    "simulate": ["simulate", "course", "-o", "OUT/d.txt", "--truth-out", "OUT/t.txt"],
    "consistency": ["consistency", "course", "--runs", "2", "--workers", "1", "--save", "OUT/c.rrd"],
    "compare": ["compare", "ISAM", "--save", "OUT/c.rrd"],
    "snapshot": ["snapshot", "RECORDING", "-o", "OUT/x.png"],
    "figures": ["figures", "RECORDING", "-o", "OUT/figures"],
    "fetch-path": ["fetch-path", "victoria-park"],
    "export-tum": ["export-tum", "DATA", "-o", "OUT/tum"],
    "export-g2o": ["export-g2o", "ISAM", "-o", "OUT/x.g2o"],
}
QUIET = {"check -o", "simulate", "export-g2o"}  # they print nothing on stdout: /dev/full there is no failure
ISAM = """\
LANDMARK 0 3 2.0 1.0 0.4 0.1 0.3
ODOMETRY 0 1 1.0 0.0 0.1 0.01 0.001 0.002 0.02 0.003 0.005
LANDMARK 1 7 5.0 1.0 0.4 0.1 0.3
ODOMETRY 1 2 1.0 0.2 -0.05 0.0001 0 0 4e-06 0 4e-06
LANDMARK 2 7 3.1 0.9 0.4 0 0.4
"""
WAYS = ("stdout closed", "stdout on /dev/full", f"files limited to {LIMIT_BYTES} bytes")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("inputs")
    run = [sys.executable, "-m", "slamviz"]
    subprocess.run([*run, "play", str(BUNDLED_DATA), "--save", str(folder / "r.rrd")], check=True, capture_output=True)
    (folder / "i.isam").write_text(ISAM)
    return {"DATA": str(BUNDLED_DATA), "RECORDING": str(folder / "r.rrd"), "ISAM": str(folder / "i.isam")}


def limit_files() -> None:
    """In the child before it runs: every file it writes stops at LIMIT_BYTES (and EFBIG, not SIGXFSZ)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT_BYTES, LIMIT_BYTES))


def run_failing(args: list[str], way: str, cwd: Path) -> tuple[int, str]:
    """(exit code, stderr) of slamviz run with its outputs failing ``way``."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}  # .pyc caches would be cut short by the limit
    command = [sys.executable, "-m", "slamviz", *args]
    if way == "stdout closed":
        done = subprocess.run(["sh", "-c", 'exec "$@" >&-', "sh", *command], cwd=cwd, env=env,
                              stderr=subprocess.PIPE, timeout=BOUND_S)
    elif way == "stdout on /dev/full":
        with open("/dev/full", "w") as full:
            done = subprocess.run(command, cwd=cwd, env=env, stdout=full, stderr=subprocess.PIPE, timeout=BOUND_S)
    else:  # stdout a pipe (play --stdout's stream is binary): only files are limited
        done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, timeout=BOUND_S, preexec_fn=limit_files)
    return done.returncode, done.stderr.decode()


@pytest.mark.slow
@pytest.mark.skipif(not Path("/dev/full").exists() or shutil.which("sh") is None, reason="needs /dev/full and sh")
@pytest.mark.parametrize("way", WAYS)
@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_ends_in_one_line_whatever_fails(tmp_path, inputs, command, way):
    out = tmp_path / "out"
    out.mkdir()
    args = [inputs.get(a, a.replace("OUT", str(out))) for a in COMMANDS[command]]
    try:
        code, stderr = run_failing(args, way, tmp_path)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{command} with {way}: still running after {BOUND_S} s")
    assert "Traceback" not in stderr, stderr[-2000:]
    # Files written in full may be named first (eval --tum-out); then one line at most.
    lines = [line for line in stderr.splitlines() if not line.startswith("slamviz: wrote ")]
    assert len(lines) <= 1, stderr[-2000:]
    # what this machine lacks: an optional package, or a renderer for snapshot and figures
    needs = ("needs" in stderr and "pip install" in stderr) or "no renderer available" in stderr
    written = [p for p in out.rglob("*") if p.is_file()]
    if way == "stdout closed":  # nothing could report the result: refused before any work
        assert code == 2 and lines == ["slamviz: cannot write the output: standard output is closed"]
        assert written == []
    elif way == "stdout on /dev/full":
        if command in QUIET:
            assert code == 0 and stderr == "", stderr
        else:  # what it says on stdout cannot be written
            assert code == 2, stderr
            assert needs or "No space left on device" in stderr, stderr
    elif code == 0:  # it wrote no file: what it printed went to a pipe
        assert written == [] and "OUT/" not in " ".join(COMMANDS[command]), command
    else:
        assert code == 2
        assert needs or "File too large" in stderr, stderr
        assert written == [], f"{command}: left {written}"  # nothing half-written
