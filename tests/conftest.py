"""Shared fixtures: paths to the bundled data and to the course files beside the project."""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import signal
import socket
import tempfile
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BUNDLED_DATA = ROOT / "data" / "data.txt"
BUNDLED_TRUTH = ROOT / "data" / "truth.txt"
SHARED_DATA = ROOT.parent / "shared" / "data"
COURSE_TRUTH = "3,6;3,12;7,8;7,14;11,6;11,12"

# A machine's PYTHONDONTWRITEBYTECODE would make each of the hundreds of ``slamviz`` processes the
# tests start compile the package again (0.1 s each); a user's Python keeps its .pyc caches. Tests
# that run a command under a file-size limit set it again for that command.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


@pytest.fixture
def course_file() -> Path:
    """../shared/data/course_data.txt, or a clean skip where it is not beside the project."""
    path = SHARED_DATA / "course_data.txt"
    if not path.is_file():
        pytest.skip(f"{path} is not present")
    return path


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def consecutive_free_ports(count: int) -> int:
    """The first of ``count`` consecutive ports of 127.0.0.1 that bind now, drawn at random below
    Linux's ephemeral range (32768 up): there no outgoing connection's local port takes one
    meanwhile (a browser's, a kernel's), and two xdist workers rarely draw the same."""
    draw = random.Random()
    for _ in range(200):
        first = draw.randrange(20000, 32768 - count)
        probes = [socket.socket() for _ in range(count)]
        try:
            for port, probe in enumerate(probes, start=first):
                probe.bind(("127.0.0.1", port))
            return first
        except OSError:
            continue
        finally:
            for probe in probes:
                probe.close()
    pytest.skip(f"no {count} consecutive free ports here")


@contextlib.contextmanager
def machine_lock(name: str, shared: bool = False):
    """Held by one test at a time on this machine, across xdist's workers (``shared``: by any number
    of tests at once, but not beside an exclusive holder). "ray": Ray's daemons, its default ports
    and ``ray stop`` are the machine's, not a test's. "quiet": the browser test, whose software-
    rendered viewer starved beside the docs' slow pages (studies on every core, gtsam's threads)."""
    with open(Path(tempfile.gettempdir()) / f"slamviz-tests-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        yield


def slamviz(*args: str, **kwargs) -> subprocess.CompletedProcess[str]:
    """Run the real command (``python -m slamviz``) and capture its output as text."""
    return subprocess.run(
        [sys.executable, "-m", "slamviz", *args], capture_output=True, text=True, **kwargs
    )


@contextlib.contextmanager
def foreground(code: str) -> Iterator[subprocess.Popen[str]]:
    """``python -c code`` as a terminal's foreground job: Ctrl-C's default handler, a process group
    of its own (the group is what a terminal signals), its output piped; the group killed after."""
    ctrl_c = "import signal\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
    process = subprocess.Popen([sys.executable, "-c", ctrl_c + code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True)
    try:
        yield process
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.communicate()


def signal_group(process: subprocess.Popen[str], signum: int, timeout: float = 60) -> tuple[str, float]:
    """``signum`` to every process of ``process``'s group, as a terminal sends it; then its stderr
    and the seconds it took to end."""
    os.killpg(process.pid, signum)
    started = time.monotonic()
    stderr = process.communicate(timeout=timeout)[1]
    return stderr, time.monotonic() - started


def assert_same_records(expected, actual) -> None:
    """Two record sequences hold the same controls and measurements (ids and values exactly)."""
    expected, actual = list(expected), list(actual)
    assert [type(r) for r in actual] == [type(r) for r in expected]
    for a, b in zip(expected, actual):
        if hasattr(a, "z"):
            assert a.landmark_ids == b.landmark_ids
            np.testing.assert_array_equal(a.z, b.z)
        else:
            assert (a.d, a.alpha) == (b.d, b.alpha)


@pytest.fixture(autouse=True)
def interruptible_children():
    """Every command a test starts takes Ctrl-C as a terminal's child does. In one CI run a SIGINT
    test saw eval run to the end (exit 0): a child inherits a blocked or ignored SIGINT, and
    something earlier in the same worker (the executors' tests start ray and dask clusters) can
    leave one so; which was not pinned down. Each test starts from a terminal's state."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
