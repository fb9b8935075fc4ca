"""Child processes that end with slamviz: a viewer, headless or served, never outlives its command."""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys

PR_SET_PDEATHSIG = 1  # prctl(2)


def dies_with_parent() -> None:
    """In a child's process before it runs (``preexec_fn``): on Linux, ask for SIGTERM when slamviz
    dies, even by SIGKILL (PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def end(process: subprocess.Popen, grace: float) -> None:
    """SIGTERM to ``process``, SIGKILL if it has not ended within ``grace`` seconds; reaped either way."""
    process.terminate()
    try:
        process.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
