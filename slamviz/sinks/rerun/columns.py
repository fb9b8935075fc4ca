"""Rows of small entities gathered and sent as columns: one ``send_columns`` per entity every
``TICK`` seconds (``FILE_TICK`` to a file) instead of one ``log`` call per row (each costs 30-80 us of Python, its data a
few). Small entities only: a batch becomes one chunk, and ``rerun rrd verify`` slows with a
chunk's rows times its bytes."""

from __future__ import annotations

import itertools
import time
import weakref
from collections.abc import Sequence

import numpy as np
import rerun as rr

TICK = 0.2  # seconds between sends: Rerun's own flush interval, so a live viewer waits no longer
#: ... and to a file, which nobody watches while it is written: fewer, longer columns (each send
#: costs its entity's arrow conversion; 1000 landmarks' 501 steps: 0.4 s less at 1 s than at 0.2 s).
FILE_TICK = 1.0
#: The streams that write a file (``output.recording_file``): their Columns send every FILE_TICK.
FILE_STREAMS: weakref.WeakSet = weakref.WeakSet()

Row = tuple[dict[str, int], dict[str, Sequence]]


class Columns:
    """Rows per entity path (and archetype and timelines), each with its time on every timeline."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.tick = FILE_TICK if rec in FILE_STREAMS else TICK
        self._rows: dict[tuple[str, type, tuple[str, ...]], list[Row]] = {}
        self._sent = time.monotonic()

    def add(self, path: str, times: dict[str, int], archetype: type, **fields: Sequence) -> None:
        """One row of ``path`` at ``times`` (timeline -> sequence): each of ``archetype``'s
        ``fields`` given as the row's batch, a sequence of its values."""
        self._rows.setdefault((path, archetype, tuple(times)), []).append((times, fields))
        if time.monotonic() - self._sent >= self.tick:
            self.flush()

    def flush(self) -> None:
        """Send every row gathered."""
        for (path, archetype, timelines), rows in self._rows.items():
            indexes = [rr.TimeColumn(name, sequence=[times[name] for times, _ in rows]) for name in timelines]
            columns = []
            for name in rows[0][1]:
                batches = [fields[name] for _, fields in rows]
                columns += archetype.columns(**{name: _joined(batches)}).partition([len(b) for b in batches])
            self.rec.send_columns(path, indexes, columns)
        self._rows = {}
        self._sent = time.monotonic()


def _joined(batches: list[Sequence]) -> Sequence:
    """The rows' batches one after the other: one array when they are arrays alike past their first axis."""
    if all(isinstance(b, np.ndarray) for b in batches) and len({b.shape[1:] for b in batches}) == 1:
        return np.concatenate(batches)
    return list(itertools.chain.from_iterable(batches))
