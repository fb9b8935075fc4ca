"""Scalar rows gathered per entity and sent as columns: one ``send_columns`` per entity every
``TICK`` seconds instead of one ``log`` call per row (each costs ~0.1 ms of Python at scale)."""

from __future__ import annotations

import time

import numpy as np
import rerun as rr

TICK = 0.2  # seconds between sends: Rerun's own flush interval, so a live viewer waits no longer


class ScalarColumns:
    """Rows of ``rr.Scalars`` per entity path, each with its time on every timeline given."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self._rows: dict[str, list[tuple[dict[str, int], np.ndarray]]] = {}
        self._sent = time.monotonic()

    def add(self, path: str, times: dict[str, int], values: float | np.ndarray) -> None:
        """One row of ``path`` at ``times`` (timeline -> sequence); the same number of values
        in every row of a path."""
        self._rows.setdefault(path, []).append((times, np.atleast_1d(np.asarray(values, dtype=np.float64))))
        if time.monotonic() - self._sent >= TICK:
            self.flush()

    def flush(self) -> None:
        """Send every row gathered."""
        for path, rows in self._rows.items():
            indexes = [rr.TimeColumn(name, sequence=[t[name] for t, _ in rows]) for name in rows[0][0]]
            self.rec.send_columns(path, indexes, rr.Scalars.columns(scalars=np.stack([v for _, v in rows])))
        self._rows = {}
        self._sent = time.monotonic()
