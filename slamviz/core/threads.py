"""BLAS threads chosen by the work (threadpoolctl).

A threaded BLAS wakes its threads at every call. On a busy machine (a grading server, a sweep's
other workers) a woken thread waits for a core: a 10x10 triangular solve that takes 11 us on one
thread took 0.4-2 ms on two. So slamviz runs BLAS on one thread, and on every core only around
the kernels big enough to gain from them: a correction's in-place syrk downdate and trsm solve
on a P of ``PARALLEL_FROM`` rows or more (``benchmarks/threads.py`` measures where two threads
start to pay, idle and under load). A user's own ``OPENBLAS_NUM_THREADS`` or ``OMP_NUM_THREADS``
(or MKL's, BLIS's) always wins: slamviz then changes no thread count. Worker processes (a
study's pool, the student worker) run on one thread each (``pin``): the pool uses the cores.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from typing import ContextManager

#: The variables by which a user chooses BLAS threads; with any of them set slamviz leaves BLAS be.
USER_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")

#: From this state size (rows of P) on, a correction's syrk and trsm run on every core.
PARALLEL_FROM = 6000


def user_chose() -> bool:
    """Whether the environment sets a BLAS thread count (the user's choice, or ``pin``'s)."""
    return any(os.environ.get(name, "").strip() for name in USER_VARIABLES)


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class _Threads:
    """The one-thread default, applied once per BLAS-bearing package (numpy's, then scipy's)."""

    def __init__(self) -> None:
        self.controller = None
        self.settled: set[str] = set()

    def settle(self, package: str) -> None:
        if package in self.settled:
            return
        self.settled.add(package)
        if user_chose():
            return
        from threadpoolctl import ThreadpoolController  # here, not at import: ~5 ms

        self.controller = ThreadpoolController().select(user_api="blas")
        self.controller.limit(limits=1)  # kept, never restored

    def for_rows(self, n: int) -> ContextManager:
        if n < PARALLEL_FROM or self.controller is None or user_chose() or cores() < 2:
            return nullcontext()
        return self.controller.limit(limits=cores())  # restores one thread on leaving


_THREADS = _Threads()


def settle(package: str = "numpy") -> None:
    """One BLAS thread for ``package``'s BLAS ("numpy", or "scipy" once ``scipy.linalg`` is
    imported: it loads its own), the first time it is named. Nothing when the user chose."""
    _THREADS.settle(package)


def for_rows(n: int) -> ContextManager:
    """``with for_rows(n):`` runs the BLAS calls inside on every core when P has ``n`` >=
    ``PARALLEL_FROM`` rows (one thread again after), and changes nothing otherwise."""
    return _THREADS.for_rows(n)


def worker_environment() -> dict[str, str]:
    """The variables that start a worker process's BLAS on one thread (none when the user chose)."""
    return {} if user_chose() else dict.fromkeys(USER_VARIABLES[:2], "1")


def pin() -> None:
    """This worker process's BLAS on one thread, for the libraries loaded now and later (through
    the environment, which its own children inherit), unless the user chose a count."""
    if user_chose():
        return
    os.environ.update(worker_environment())
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
