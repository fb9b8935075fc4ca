"""Drive a filter through a dataset, one step result per record, its state checked after each."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from slamviz.core.divergence import check_blocks, check_factorisable, check_numbers, check_pose
from slamviz.core.errors import DivergenceError
from slamviz.core.filters import Filter
from slamviz.core.filters.linearisation import Linearisation
from slamviz.core.filters.protocol import Scoped, Settles, capability
from slamviz.core.records import Dataset, Measurement, Record
from slamviz.core.steps import Innovation, PredictStep, Step

#: What the run loop hands each correction's innovations to (a sink's ``substep``).
Innovations = Callable[[tuple[Innovation, ...]], None]


def run_steps(filter: Filter, dataset: Dataset, on_correction: Innovations | None = None) -> Iterator[Step]:
    """Initialise from the first line, then predict or update for each later record, in order
    (``on_correction``: see ``Filter.update``).

    The state is checked after every correction and step (``slamviz.core.divergence``): where it
    breaks, a ``DivergenceError`` names the step, the source line and what broke, and nothing of
    that step is yielded. A predict changes the pose rows and columns only (docs/model.md "Motion"),
    so only those are checked then. Floating-point warnings are silenced inside the filter's
    operations: the checks say what they would have meant. A filter with ``settle`` (the
    compressed form) is settled after the last record, before its step is yielded."""
    outside = np.geterr()
    last = len(dataset.records)
    scope = _scope(filter)
    settles = capability(filter, Settles)
    for index, record in enumerate((dataset.first, *dataset.records)):
        try:
            with np.errstate(all="ignore"):
                step = _apply(filter, record, index == 0, on_correction, outside, scope)
                if index == last and settles is not None:
                    settles.settle()  # the compressed form's last global update: the last step's state exact
                checked = scope()
                if isinstance(step, PredictStep):
                    check_pose(checked, step.posterior)
                else:
                    check_numbers(checked, getattr(step, "innovations", ()), getattr(step, "nis", 0.0))
                    check_blocks(checked, step.posterior)
        except DivergenceError as exc:
            raise exc.at(index, record.line or None, dataset.path) from None
        yield step


def _apply(filter: Filter, record: Record, first: bool, on_correction: Innovations | None, outside: dict,
           scope: Callable[[], object]) -> Step:
    """The filter's operation for ``record``; each correction's numbers checked (in ``scope()``)
    before the next correction and before ``on_correction`` sees it (under the caller's
    floating-point settings, ``outside``)."""
    if first:
        return filter.initialise(record)
    if not isinstance(record, Measurement):
        return filter.predict(record)

    def checked(correction: Linearisation) -> None:
        check_numbers(scope(), correction.innovations)
        if on_correction is not None:
            with np.errstate(**outside):
                on_correction(correction.innovations)

    return filter.update(record, checked)


def _scope(filter: Filter) -> Callable[[], object]:
    """What reads the part of ``filter``'s state its last operation can have changed
    (``checked_scope``, the compressed form's region between global updates), else the filter
    itself. Looked up once a run: a layer's engines are fixed, and the lookup (a protocol's
    isinstance per layer) takes 27 us through one layer, 0.15-0.27 s over the 5500 corrections and
    steps of a 1000-landmark run."""
    scoped = capability(filter, Scoped)
    return (lambda: filter) if scoped is None else scoped.checked_scope


def check_final_covariance(filter: Filter, dataset: Dataset) -> None:
    """After a run: the whole P factorised once (``divergence.check_factorisable``, O(n^3)), a
    ``DivergenceError`` located at the last step if it has no Cholesky factor."""
    try:
        check_factorisable(filter.P)
    except DivergenceError as exc:
        last = dataset.records[-1] if dataset.records else dataset.first
        raise exc.at(len(dataset.records), last.line or None, dataset.path) from None


def run(filter: Filter, dataset: Dataset) -> Filter:
    """Run the whole dataset through ``filter`` with no sink; returns the filter."""
    for _ in run_steps(filter, dataset):
        pass
    return filter
