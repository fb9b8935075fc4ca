"""Child processes that end with slamviz: a viewer, headless or served, never outlives its command."""

from __future__ import annotations

import ctypes
import signal
import sys

PR_SET_PDEATHSIG = 1  # prctl(2)


def dies_with_parent() -> None:
    """In a child's process before it runs (``preexec_fn``): on Linux, ask for SIGTERM when slamviz
    dies, even by SIGKILL (PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
