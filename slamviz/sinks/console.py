"""The console: a progress bar for long runs (a sink), the one-line summary, plain-text tables.

How much it says follows the level of the ``slamviz`` logger, which the command line's -q and -v
set: at ERROR (-q) no bar is drawn and no status line said; at INFO (-v) the command line also
prints what slamviz logs (where the runs execute, how long each phase took). Left unset, as in a
program that uses slamviz, the bar and the status lines are as without -q.
"""

from __future__ import annotations

import logging
import sys
import time
from types import TracebackType
from typing import TextIO

import numpy as np

from slamviz.core.association.decisions import Tally
from slamviz.core.evaluation import LandmarkErrors
from slamviz.core.filters import Associates, Filter, FilterConfig, Forgets, capability, unplaced
from slamviz.core.models import family_of
from slamviz.core.models.anchored import SPREAD as ANCHOR_SPREAD
from slamviz.core.models.delayed import SPREAD
from slamviz.core.numerics import Matrix
from slamviz.core.records import Dataset
from slamviz.core.steps import State
from slamviz.sinks.base import Outcome, Sink

DELAY_S = 1.0  # runs shorter than this show no bar
REFRESH_S = 0.1
WIDTH = 30
LOG = logging.getLogger("slamviz")


def quiet() -> bool:
    """Whether -q asked for the results and errors only."""
    return LOG.level >= logging.ERROR


class Progress(Sink):
    """``[#####.....] 120/500 steps`` on stderr, drawn only on a terminal (and not with -q) and
    only once a run has taken ``DELAY_S``; erased when the run ends. ``erase`` also clears it for a
    line printed meanwhile; the next ``update`` draws it again."""

    def __init__(self, total: int = 0, what: str = "steps", stream: TextIO | None = None) -> None:
        self.total, self.what = total, what
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() and not quiet()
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
        self.erase()

    def erase(self) -> None:
        """Remove the bar, if it was drawn."""
        if self._drawn_at:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._drawn_at = 0.0

    # -- as a sink ------------------------------------------------------------------------
    def start(self, dataset: Dataset) -> None:
        self.total = len(dataset.records) + 1

    def step(self, index: int, step: object, state: State, last: bool) -> None:
        self.update()

    def finish(self, outcome: Outcome) -> None:
        self.erase()


MAX_UNPLACED = 6  # the unplaced landmarks listed by name


def summary(records: int, written: str | None, errors: LandmarkErrors | None) -> str:
    """Records processed, file written, mean landmark errors when truth is known."""
    parts = [f"{records} records processed"]
    if written is not None:
        parts.append(f"wrote {written}")
    if errors is not None:
        parts.append(error_means(errors))
    return "slamviz: " + "; ".join(parts)


def error_means(errors: LandmarkErrors) -> str:
    """The mean landmark errors, a run's result (``-q`` keeps it)."""
    return (
        f"landmark error mean: Euclidean {errors.mean_euclidean:.4f} m, Mahalanobis {distance(errors.mean_mahalanobis)}"
        + (f" ({errors.undefined} landmarks without one: P_jj not positive definite)" if errors.undefined else "")
    )


def unplaced_summary(waiting: dict[int, int], mapped: int, forgotten: int = 0) -> str | None:
    """One line on the landmarks observed but never placed (``filters.unplaced``), beside the
    ``mapped`` ones and the ``forgotten`` ones (placed, then forgotten: an empty map at the end is
    dead reckoning only when there were none); None when every landmark observed was placed."""
    if not waiting:
        return None
    listed = ", ".join(f"L{j} {n}" for j, n in sorted(waiting.items())[:MAX_UNPLACED])
    more = f" and {len(waiting) - MAX_UNPLACED} more" if len(waiting) > MAX_UNPLACED else ""
    if mapped:
        outcome = f"{mapped} {'is' if mapped == 1 else 'are'} in the map"
    elif forgotten:
        outcome = f"none is in the map at the end: the {forgotten} placed {'was' if forgotten == 1 else 'were'} forgotten"
    else:
        outcome = "none is in the map, so the pose is dead reckoning"
    return (
        f"slamviz: {len(waiting)} landmark{'s' if len(waiting) > 1 else ''} observed but never placed "
        f"(observations: {listed}{more}); {outcome}. A landmark is placed once its observations fix it: ranges "
        f"need a baseline off their line (a fit within {100 * SPREAD:.0f}% of its distance), bearings two rays far "
        f"enough apart for the odometry between them (within {100 * ANCHOR_SPREAD:.0f}%; docs/models.md)"
    )


def run_notes(engine: Filter) -> list[str]:
    """What a run's summary adds about ``engine``: the landmarks it never placed, its associations."""
    forgets = capability(engine, Forgets)
    notes = [unplaced_summary(unplaced(engine), len(engine.landmark_ids), len(forgets.forgotten) if forgets else 0)]
    if forgets is not None and (n := len(forgets.unplaced_forgotten)):
        notes.append(f"slamviz: {n} landmark{'s were' if n > 1 else ' was'} forgotten before {'they were' if n > 1 else 'it was'} "
                     "placed (--max-landmarks, --forget-beyond); one seen again enters anew")
    if (associates := capability(engine, Associates)) is not None:
        notes.append(association_summary(associates.tally))
    return [note for note in notes if note is not None]


def jacobians_said(config: FilterConfig) -> str:
    """", first-estimate Jacobians" where the run's are not the plain EKF's, else ""."""
    return f", {config.jacobians} Jacobians" if config.jacobians != "current" else ""


def association_summary(tally: Tally) -> str:
    """The run's association in two lines: the map, and (with truth) precision and recall."""
    text = f"association {tally.method}: {tally.scans} scans, {tally.map_landmarks} landmarks in the map"
    if tally.labelled:
        v = tally.verdicts
        text += (
            f" ({len(tally.seen)} true landmarks seen)\npairings: precision {tally.precision:.4f}, recall "
            f"{tally.recall:.4f}; {v['correct']} correct, {v['wrong']} wrong, {v['spurious']} clutter paired, "
            f"{v['missed'] + v['duplicate']} missed ({v['duplicate']} started a duplicate)"
        )
    if tally.budget_spent:
        text += f"\nJCBB spent its node budget on {tally.budget_spent} scans (those fell back to nearest neighbour)"
    return text


def distance(m: float) -> str:
    """A Mahalanobis distance, or n/a where none exists (P_jj not positive definite)."""
    return f"{m:.4f}" if np.isfinite(m) else "n/a"


def say(text: str, stream: TextIO | None = None) -> None:
    print(text, file=stream or sys.stdout, flush=True)


def status(text: str, stream: TextIO | None = None) -> None:
    """``say`` a line about what was done (records processed, files written), not a result: -q drops it."""
    if not quiet():
        say(text, stream)


def run_header(dataset: Dataset, config: FilterConfig) -> str:
    """One line naming the data and the filter settings."""
    if family_of(dataset).noise_from_records:
        sigmas = "noise from each line of the file"
    else:
        sigmas = ", ".join(f"{name}={value:g}" for name, value in config.sigmas.as_dict().items())
    landmarks = f"{dataset.k} landmarks" if dataset.identified else "scans without landmark ids"
    return (
        f"{dataset.path}: {landmarks}, {len(dataset.records)} records after the first "
        f"line ({dataset.controls} controls); update {config.update}, "
        f"init cross-cov {config.init_cross_cov}{jacobians_said(config)}; {sigmas}"
    )


def estimates_table(engine: State) -> str:
    """The final landmark estimates, one row each."""
    rows = ["landmark   estimate x   estimate y"]
    rows += [
        f"L{j:<8d} {x:11.4f}  {y:11.4f}" for j, (x, y) in zip(engine.landmark_ids, engine.landmark_means())
    ]
    return "\n".join(rows)


def errors_table(errors: LandmarkErrors) -> str:
    """Per landmark: estimate, truth, Euclidean and Mahalanobis distance; then their means."""
    rows = [
        "landmark   estimate (x, y)       truth (x, y)          euclidean  mahalanobis",
    ]
    for j, est, true, e, m in zip(
        errors.ids, errors.estimates, errors.truth, errors.euclidean, errors.mahalanobis
    ):
        rows.append(f"L{j:<8d} {_pair(est)}  {_pair(true)}  {e:9.4f}  {distance(m):>11s}")
    rows.append(f"{'mean':<54s}{errors.mean_euclidean:9.4f}  {distance(errors.mean_mahalanobis):>11s}")
    return "\n".join(rows)


def covariance_text(P: Matrix) -> str:
    """P with 4 decimals, one row per line."""
    return np.array2string(
        np.asarray(P), precision=4, suppress_small=True, max_line_width=10_000, threshold=10**9,
        floatmode="fixed",
    )


def _pair(point: np.ndarray) -> str:
    return f"({point[0]:8.4f}, {point[1]:8.4f})"
