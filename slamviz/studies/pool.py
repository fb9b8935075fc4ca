"""Independent filter runs in worker processes."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

T = TypeVar("T")


def parallel_map(fn: Callable[..., T], *iterables: Iterable, workers: int | None = None, chunksize: int = 1) -> list[T]:
    """``[fn(*args) for args in zip(*iterables)]`` in ``workers`` processes (default: one per
    core), in order. The workers are spawned, not forked, so none inherits the parent's threads
    (Rerun's among them)."""
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(fn, *iterables, chunksize=chunksize))
