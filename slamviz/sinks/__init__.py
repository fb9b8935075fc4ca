"""Sinks: what consumes a run's step results (the Rerun recorder, the console, signal checks),
and the one run loop that drives any list of them.

A sink never changes the filter; it reads the state views it is handed while it handles a step.
Adding a sink: a subclass of ``Sink`` (``base.py``: every method a no-op) overriding what it needs,
in a module of this package, passed in the ``sinks`` list of ``drive`` (or of
``sinks.rerun.record.record_run``, beside the recorder).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

from slamviz.core.evaluation import LandmarkErrors, landmark_errors
from slamviz.core.filters import Filter
from slamviz.core.records import Dataset
from slamviz.core.run import run_steps
from slamviz.core.steps import Innovation, State, Step
from slamviz.sinks.base import Outcome, Sink

__all__ = ["Outcome", "Sink", "drive", "filter_pairs", "run_filter"]


def drive(pairs: Iterable[tuple[Step, State]], dataset: Dataset, sinks: Sequence[Sink]) -> LandmarkErrors | None:
    """The run loop: hand each (step result, state after it) of a run over ``dataset`` to every
    sink in order, then finish them all with the run's ``Outcome`` (also when a sink or the run
    raises: a sink whose ``finish`` raises does not keep the others from finishing; the run's own
    error wins over theirs); returns the final landmark errors against ``dataset.truth`` (None
    without truth or steps)."""
    for sink in sinks:
        sink.start(dataset)
    total = len(dataset.records) + 1
    state, errors, failure = None, None, None
    try:
        for index, (step, state) in enumerate(pairs):
            for sink in sinks:
                sink.step(index, step, state, index == total - 1)
        if state is not None and dataset.truth is not None:
            errors = landmark_errors(state, dataset.truth)
    except BaseException as exc:  # Stopped and KeyboardInterrupt too: every sink finishes first
        failure = exc
    outcome = Outcome(failure is None, state, errors)
    for sink in sinks:
        try:
            sink.finish(outcome)
        except BaseException as exc:
            failure = failure or exc
    if failure is not None:
        raise failure
    return errors


def filter_pairs(filter: Filter, dataset: Dataset, sinks: Sequence[Sink]) -> Iterator[tuple[Step, Filter]]:
    """A filter's run over ``dataset`` as ``drive`` takes it, every correction handed to the
    sinks' ``substep`` as it happens."""

    def correction(innovations: tuple[Innovation, ...]) -> None:
        for sink in sinks:
            sink.substep(innovations, filter)

    return ((step, filter) for step in run_steps(filter, dataset, correction))


def run_filter(filter: Filter, dataset: Dataset, sinks: Sequence[Sink]) -> LandmarkErrors | None:
    """``filter`` over ``dataset`` with every step handed to ``sinks`` (see ``drive``)."""
    return drive(filter_pairs(filter, dataset, sinks), dataset, sinks)
