"""Drive an engine through a dataset, one step result per record."""

from __future__ import annotations

from collections.abc import Callable, Iterator

from slamviz.dataset import Dataset, Measurement
from slamviz.engine import EkfSlam, FilterConfig
from slamviz.filter_models import models_for
from slamviz.steps import Innovation, Step


def engine_for(dataset: Dataset, config: FilterConfig) -> EkfSlam:
    """A filter in the motion and measurement models ``dataset`` is written in."""
    return EkfSlam(config, models_for(dataset, config.sigmas))


def run_steps(
    engine: EkfSlam, dataset: Dataset, on_correction: Callable[[tuple[Innovation, ...]], None] | None = None
) -> Iterator[Step]:
    """Initialise from the first line, then predict or update for each later record, in order
    (``on_correction``: see ``EkfSlam.update``)."""
    yield engine.initialise(dataset.first)
    for record in dataset.records:
        if isinstance(record, Measurement):
            yield engine.update(record, on_correction)
        else:
            yield engine.predict(record)


def run(engine: EkfSlam, dataset: Dataset) -> EkfSlam:
    """Run the whole dataset through ``engine`` with no sink; returns the engine."""
    for _ in run_steps(engine, dataset):
        pass
    return engine
