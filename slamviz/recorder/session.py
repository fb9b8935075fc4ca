"""One filter run recorded: the engine, the recorder and the console wired for a dataset."""

from __future__ import annotations

import rerun as rr

from slamviz.console import Progress
from slamviz.dataset import Dataset, Measurement, Truth
from slamviz.ellipse import MANY, SAMPLES, SAMPLES_AT_SCALE
from slamviz.engine import FilterConfig
from slamviz.evaluation import LandmarkErrors, landmark_errors
from slamviz.recorder.documents import description, evaluation
from slamviz.recorder.recorder import Recorder
from slamviz.runner import engine_for, run_steps
from slamviz.stopping import StopRequests

HEATMAPS_AT_SCALE = 10


def default_heatmap_every(k: int, steps: int) -> int:
    """Every step for maps up to 100 landmarks; else about 10 heatmaps per run (the pair for a
    1000-landmark P costs ~60 ms, a few update steps: materialise, normalise, pool twice)."""
    return 1 if k <= 100 else max(1, steps // HEATMAPS_AT_SCALE)


#: Landmark ellipse points a recording holds at most by default (8 bytes each, before compression).
ELLIPSE_POINTS = 2_000_000


def default_ellipses_every(dataset: Dataset) -> int:
    """Every update while all of its landmark ellipses fit ``ELLIPSE_POINTS``; else every N-th, so
    that they do (the course: 1; Victoria Park, 151 landmarks over 3331 updates: 7)."""
    updates = sum(isinstance(r, Measurement) for r in dataset.records)
    samples = SAMPLES if dataset.k <= MANY else SAMPLES_AT_SCALE
    return max(1, -(-updates * dataset.k * (samples + 1) // ELLIPSE_POINTS))


def record(
    rec: rr.RecordingStream,
    dataset: Dataset,
    config: FilterConfig,
    truth: Truth | None,
    ellipse_sigma: float,
    stop: StopRequests,
    substeps: bool = False,
    heatmap_every: int | None = None,
    ellipses_every: int | None = None,
) -> LandmarkErrors | None:
    """Run the filter over ``dataset`` and log every step; the evaluation too when truth is known.

    ``stop.check()`` runs after every step, so a signal ends the run between steps."""
    steps = len(dataset.records) + 1
    engine = engine_for(dataset, config)
    recorder = Recorder(
        rec, engine.models, ellipse_sigma=ellipse_sigma, truth=truth, substeps=substeps,
        heatmap_every=heatmap_every or default_heatmap_every(dataset.k, steps),
        ellipses_every=ellipses_every or default_ellipses_every(dataset),
    )
    recorder.log_setup(description(dataset, config, ellipse_sigma), dataset, config.initial_pose)
    with Progress(len(dataset.records) + 1) as bar:
        def on_correction(innovations):
            recorder.log_substep(innovations, engine)

        try:
            for index, step in enumerate(run_steps(engine, dataset, on_correction if substeps else None)):
                recorder.log_step(index, step, engine, last=index == steps - 1)
                bar.update()
                stop.check()
        finally:
            recorder.finish()  # a live viewer gets every row logged, even when a run is stopped
    if truth is None:
        return None
    errors = landmark_errors(engine, truth)
    if errors is not None:
        recorder.log_evaluation(evaluation(errors))
    return errors
