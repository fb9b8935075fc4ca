"""The machine states the benchmarks compare: under load (``--load N``: N busy processes beside
the run), and BLAS on one thread (the reference of the goals "under load within 1.5x of the
single-threaded idle figure"). Every other figure is slamviz's default configuration.

Each busy process spins in plain Python (one core's worth of work, no memory, no I/O) until the
benchmark ends it, or at most ``LIMIT_S`` seconds, whichever comes first: nothing outlives a
benchmark that is killed. ``BUSY_NICE=N`` in the environment starts them at niceness N (the test
suite's tiny runs: 19, so that they spin only on what the suite's other tests leave idle).
Figures measured under load are printed beside the idle ones, so that each ratio compares runs of
one machine state.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

LIMIT_S = 1800  # a busy process ends by itself after this, even if its benchmark died
SPIN = f"import time\nend = time.monotonic() + {LIMIT_S}\nprint(flush=True)\nwhile time.monotonic() < end:\n    pass\n"


def _niceness() -> int:
    """``BUSY_NICE``, an integer; a value that is not one stops the benchmark in one line."""
    value = os.environ.get("BUSY_NICE", "0")
    try:
        return int(value)
    except ValueError:
        raise SystemExit(f"BUSY_NICE={value!r}: the busy processes' niceness is an integer (0 to 19)") from None


@contextmanager
def busy(n: int) -> Iterator[None]:
    """``n`` spinning processes while the block runs (it starts once every one spins); ended
    (killed and reaped) on leaving it."""
    niceness = _niceness()
    nice = (lambda: os.nice(niceness)) if niceness else None
    processes = [subprocess.Popen([sys.executable, "-c", SPIN], stdout=subprocess.PIPE, preexec_fn=nice) for _ in range(n)]
    try:
        for p in processes:
            p.stdout.readline()  # it prints a line just before it spins
        yield
    finally:
        for p in processes:
            p.kill()
        for p in processes:
            p.wait()
            p.stdout.close()


def idle_and_loaded(measure: Callable[[], object], load: int) -> dict[str, object]:
    """``{"idle": measure()}``, and with ``load`` busy processes beside it ``"load N"``'s too."""
    result = {"idle": measure()}
    if load:
        with busy(load):
            result[f"load {load}"] = measure()
    return result


def benchmark_parser(doc: str, load: int = 2) -> argparse.ArgumentParser:
    """A benchmark's command line, described by its ``doc``, with the options every benchmark has:
    ``--load N`` (the busy processes of the run printed beside the idle one; 0: none) and ``--json``."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--load", type=int, default=load, metavar="N",
        help=f"also measure with N busy processes beside the run (default {load}; 0: idle only)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


@contextmanager
def single_threaded() -> Iterator[None]:
    """BLAS on one thread, as a user's ``OPENBLAS_NUM_THREADS=1`` gives it: slamviz sees the user's
    choice and changes no thread count (``core.threads``). The reference the load figures are
    compared with."""
    from threadpoolctl import threadpool_limits

    before = os.environ.get("OPENBLAS_NUM_THREADS")
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
    finally:
        if before is None:
            del os.environ["OPENBLAS_NUM_THREADS"]
        else:
            os.environ["OPENBLAS_NUM_THREADS"] = before
