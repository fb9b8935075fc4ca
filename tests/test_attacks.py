"""A student file that attacks the grader: each escape the worker's channel and containment close,
tried by a test student written for slamviz, and the grader's answer to it.

Every attack runs at import (module level), through the real command, with the student's file in
a folder every user may read (so that, as root, the worker runs as ``nobody``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import slamviz
from students import CORRECT

# The student's end of the channel: the one socket among its descriptors.
FIND_SOCKET = """
import os, socket, stat
def channel():
    for fd in map(int, os.listdir('/proc/self/fd')):
        try:
            if stat.S_ISSOCK(os.fstat(fd).st_mode):
                return socket.socket(fileno=fd)
        except OSError:
            pass
"""
as_root = pytest.mark.skipif(os.geteuid() != 0, reason="only a grader run as root hands the worker another user")


def attack(tmp_path_factory, name: str, code: str):
    """A correct filter that runs ``code`` when imported, in a folder readable by every user."""
    folder = tmp_path_factory.mktemp(name)
    for parent in (folder, *folder.parents):
        if parent.stat().st_uid == os.geteuid():
            parent.chmod(parent.stat().st_mode | 0o055)  # readable and listable by all (pytest's are 0700)
    path = folder / "ekf_slam.py"
    path.write_text(FIND_SOCKET + code + CORRECT)
    path.chmod(0o644)
    return path


def checked(path, *options: str, limit: float = 60.0):
    """``slamviz check PATH --json`` within ``limit`` seconds: (its process, its one report)."""
    start = time.monotonic()
    done = slamviz("check", str(path), "--json", *options, timeout=limit)
    assert time.monotonic() - start < limit
    return done, json.loads(done.stdout)["submissions"][0]


def test_a_crafted_pickle_on_the_channel_is_refused_as_data(tmp_path_factory, tmp_path):
    marker = tmp_path / "executed"
    payload = (
        f"import pickle, struct\nclass Run:\n    def __reduce__(self):\n        return (open, ({str(marker)!r}, 'w'))\n"
        "data = pickle.dumps(('loaded', Run()))\nheld = channel()\nheld.sendall(struct.pack('>I', len(data)) + data)\n"
        "import time\ntime.sleep(30)\n"
    )
    done, report = checked(attack(tmp_path_factory, "pickle", payload), "--timeout", "2")
    assert done.returncode == 1 and not marker.exists()  # nothing of the student's ran in slamviz
    [failed] = [f for f in report["findings"] if not f["passed"]]
    assert "importing the file sent what is not a reply" in failed["message"]


def test_half_a_header_and_a_sleep_cannot_outlast_the_time_limit(tmp_path_factory):
    code = "held = channel()\nheld.sendall(b'\\x00\\x00')\nimport time\ntime.sleep(120)\n"
    done, report = checked(attack(tmp_path_factory, "header", code), "--timeout", "1", limit=30)
    assert report["verdict"] == "timed out"
    assert "importing the file did not return within 4 s" in report["findings"][0]["message"]


def test_a_shut_channel_and_a_process_that_lives_on_end_in_one_finding(tmp_path_factory):
    code = "import socket, time\nheld = channel()\nheld.shutdown(socket.SHUT_RDWR)\ntime.sleep(120)\n"
    done, report = checked(attack(tmp_path_factory, "shutdown", code), "--timeout", "1", limit=30)
    assert report["findings"][0]["message"] == "importing the file closed the channel to slamviz (stopped)"


def test_forked_children_do_not_outlive_the_grader(tmp_path_factory, tmp_path):
    pids = tmp_path / "pids"
    pids.touch(mode=0o666)
    pids.chmod(0o666)
    code = (
        "import os, time\nfor _ in range(20):\n    if os.fork() == 0:\n"
        f"        open({str(pids)!r}, 'a').write(f'{{os.getpid()}}\\n')\n        time.sleep(120)\n        os._exit(0)\n"
        "time.sleep(0.5)\n"
    )
    done, report = checked(attack(tmp_path_factory, "fork", code), "--timeout", "2")
    assert report["verdict"] == "passed"
    children = [int(p) for p in pids.read_text().split()]
    assert len(children) == 20
    time.sleep(0.5)
    assert [pid for pid in children if running(pid)] == []


def running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (killed, waiting for init to reap it)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def test_the_graders_environment_is_not_the_students(tmp_path_factory):
    code = ("import os\nif 'SLAMVIZ_TEST_SECRET' in os.environ:\n"
            "    raise RuntimeError(os.environ['SLAMVIZ_TEST_SECRET'])\n")
    done = slamviz("check", str(attack(tmp_path_factory, "environment", code)), "--json",
                   env={**os.environ, "SLAMVIZ_TEST_SECRET": "token-1234"})
    assert done.returncode == 0 and "token-1234" not in done.stdout


def readable_by_all(python: str) -> bool:
    """Whether every user can run ``python`` with numpy: the worker can then drop root."""
    probe = "import os, numpy; print(os.__file__); print(numpy.__file__)"
    try:
        found = subprocess.run([python, "-c", probe], capture_output=True, text=True, timeout=60)
    except OSError:
        return False
    paths = [Path(python).resolve(), *map(Path, found.stdout.split())] if found.returncode == 0 else []
    return bool(paths) and all(os.stat(p).st_mode & 0o001 for path in paths for p in path.parents)


@as_root
@pytest.mark.parametrize("python", [sys.executable, "/usr/bin/python3"], ids=["slamviz's", "the system's"])
def test_as_root_the_student_can_neither_kill_the_grader_nor_write_into_its_output(tmp_path_factory, python):
    if not readable_by_all(python):
        pytest.skip(f"{python} (with numpy) is not readable by every user, so the worker would stay root")
    code = (
        "import os, signal\nfor attempt in (lambda: os.kill(os.getppid(), signal.SIGKILL),\n"
        "                lambda: open(f'/proc/{os.getppid()}/fd/1', 'w').write('{\"garbage\": 1}\\n')):\n"
        "    try:\n        attempt()\n    except OSError:\n        pass\n"
        "if os.geteuid() == 0:\n    raise RuntimeError('still root')\n"
    )
    done, report = checked(attack(tmp_path_factory, "escape", code), "--python", python)
    assert done.returncode == 0 and report["verdict"] == "passed"  # alive, and its stdout is one JSON object


def test_an_integer_beyond_64_bits_is_the_students_failure(tmp_path_factory):
    source = CORRECT.replace("    return k, landmark, landmark_cov\n", "    return 10**400, landmark, landmark_cov\n")
    path = attack(tmp_path_factory, "huge", "")
    path.write_text(source)
    done, report = checked(path)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    failed = [f for f in report["findings"] if not f["passed"]]
    assert failed[0]["function"] == "init_landmarks" and "beyond 64 bits" in failed[0]["message"]
