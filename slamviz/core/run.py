"""Drive a filter through a dataset, one step result per record."""

from __future__ import annotations

from collections.abc import Iterator

from slamviz.core.filters import Filter
from slamviz.core.filters.protocol import Correction
from slamviz.core.records import Dataset, Measurement
from slamviz.core.steps import Step


def run_steps(filter: Filter, dataset: Dataset, on_correction: Correction | None = None) -> Iterator[Step]:
    """Initialise from the first line, then predict or update for each later record, in order
    (``on_correction``: see ``Filter.update``)."""
    yield filter.initialise(dataset.first)
    for record in dataset.records:
        if isinstance(record, Measurement):
            yield filter.update(record, on_correction)
        else:
            yield filter.predict(record)


def run(filter: Filter, dataset: Dataset) -> Filter:
    """Run the whole dataset through ``filter`` with no sink; returns the filter."""
    for _ in run_steps(filter, dataset):
        pass
    return filter

