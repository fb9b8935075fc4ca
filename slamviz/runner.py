"""Drive an engine through a dataset, one step result per record."""

from __future__ import annotations

from collections.abc import Callable, Iterator

from slamviz.dataset import Control, Dataset
from slamviz.engine import EkfSlam
from slamviz.steps import Innovation, Step


def run_steps(
    engine: EkfSlam, dataset: Dataset, on_correction: Callable[[tuple[Innovation, ...]], None] | None = None
) -> Iterator[Step]:
    """Initialise from the first line, then predict or update for each later record, in order
    (``on_correction``: see ``EkfSlam.update``)."""
    yield engine.initialise(dataset.first)
    for record in dataset.records:
        if isinstance(record, Control):
            yield engine.predict(record)
        else:
            yield engine.update(record, on_correction)


def run(engine: EkfSlam, dataset: Dataset) -> EkfSlam:
    """Run the whole dataset through ``engine`` with no sink; returns the engine."""
    for _ in run_steps(engine, dataset):
        pass
    return engine
