"""The console sink: a progress bar for long runs and the one-line summary."""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

from slamviz.evaluation import LandmarkErrors

DELAY_S = 1.0  # runs shorter than this show no bar
REFRESH_S = 0.1
WIDTH = 30


class Progress:
    """``[#####.....] 120/500 steps`` on stderr, drawn only on a terminal and only once a run
    has taken ``DELAY_S``; erased when the run ends."""

    def __init__(self, total: int, what: str = "steps", stream: TextIO | None = None) -> None:
        self.total, self.what = total, what
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self.done = 0
        self._start = time.monotonic()
        self._drawn_at = 0.0

    def update(self, n: int = 1) -> None:
        self.done += n
        now = time.monotonic()
        if self.enabled and now - self._start >= DELAY_S and now - self._drawn_at >= REFRESH_S:
            filled = WIDTH * self.done // max(self.total, 1)
            bar = "#" * filled + "." * (WIDTH - filled)
            self.stream.write(f"\r[{bar}] {self.done}/{self.total} {self.what}")
            self.stream.flush()
            self._drawn_at = now

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._drawn_at:
            self.stream.write("\r\033[K")
            self.stream.flush()


def summary(records: int, written: str | None, errors: LandmarkErrors | None) -> str:
    """Records processed, file written, mean landmark errors when truth is known."""
    parts = [f"{records} records processed"]
    if written is not None:
        parts.append(f"wrote {written}")
    if errors is not None:
        parts.append(
            f"landmark error mean: Euclidean {errors.mean_euclidean:.4f} m, "
            f"Mahalanobis {errors.mean_mahalanobis:.4f}"
        )
    return "slamviz: " + "; ".join(parts)


def say(text: str, stream: TextIO | None = None) -> None:
    print(text, file=stream or sys.stdout, flush=True)
