"""One filter run recorded: a Recorder for the dataset, with other sinks beside it, driven by
the run loop; the cadences that keep big runs small."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.evaluation import LandmarkErrors
from slamviz.core.filters import Filter, FilterConfig, filter_for
from slamviz.core.numerics import MANY, SAMPLES, SAMPLES_AT_SCALE, Matrix
from slamviz.core.records import Dataset, Measurement
from slamviz.sinks import Sink, run_filter
from slamviz.sinks.rerun.recorder import Recorder

HEATMAPS_AT_SCALE = 10
HEATMAP_CHEAP_LANDMARKS = 1000


def default_heatmap_every(k: int, steps: int) -> int:
    """Every step for maps up to 100 landmarks; else about 10 heatmaps per run up to 1000
    landmarks (the pair for a 1000-landmark P costs ~45 ms, two update steps: materialise,
    normalise, pool twice), and fewer as k^2 above (a heatmap reads all of P: the compressed
    form's local step does not), down to the first step and the last."""
    if k <= 100:
        return 1
    count = HEATMAPS_AT_SCALE * min(1.0, (HEATMAP_CHEAP_LANDMARKS / k) ** 2)
    return max(1, int(steps // max(1.0, count)))


#: Pose ellipses of each kind History shows at most by default: more make a solid band.
HISTORY_POSES = 300


def default_history_every(steps: int) -> int:
    """History's pose ellipses every step while they are at most HISTORY_POSES, else every N-th
    (the course: 1; Victoria Park's 10300 steps: 35)."""
    return max(1, -(-steps // HISTORY_POSES))


#: Landmark ellipse points a recording holds at most by default (8 bytes each, before compression).
ELLIPSE_POINTS = 2_000_000
#: Of those, the points History draws at most by default: more paint slowly on a CPU renderer
#: and pile up into blobs.
HISTORY_ELLIPSE_POINTS = 200_000


def ellipse_load(dataset: Dataset) -> tuple[int, int]:
    """(the run's updates, the points of one set of landmark ellipses at the map's full size)."""
    updates = sum(isinstance(r, Measurement) for r in dataset.records)
    samples = SAMPLES if dataset.k <= MANY else SAMPLES_AT_SCALE
    return updates, dataset.k * (samples + 1)


def default_ellipses_every(dataset: Dataset) -> int:
    """Every update while all of its landmark ellipses fit ``ELLIPSE_POINTS``; else every N-th, so
    that they do (the course: 1; Victoria Park, 151 landmarks over 3331 updates: 7)."""
    updates, points = ellipse_load(dataset)
    return max(1, -(-updates * points // ELLIPSE_POINTS))


def default_landmark_history_every(dataset: Dataset, ellipses_every: int) -> int:
    """History's landmark ellipses: every N-th set of those logged every ``ellipses_every``
    updates, so that History holds at most ``HISTORY_ELLIPSE_POINTS`` (the course: every set;
    Victoria Park: every 9th, 54 of its 477)."""
    updates, points = ellipse_load(dataset)
    sets = -(-updates // ellipses_every)
    return max(1, -(-sets * points // HISTORY_ELLIPSE_POINTS))


def record_run(
    rec: rr.RecordingStream,
    dataset: Dataset,
    config: FilterConfig,
    *,
    ellipse_sigma: float = 3.0,
    substeps: bool = False,
    heatmap_every: int | None = None,
    ellipses_every: int | None = None,
    filter: Filter | None = None,
    sinks: Sequence[Sink] = (),
    refit: Callable[[Matrix, dict[str, float]], rrb.Blueprint] | None = None,
) -> LandmarkErrors | None:
    """Run ``filter`` (default: the EKF for ``dataset`` and ``config``) over ``dataset`` and log
    every step to ``rec``, the evaluation too when the dataset has truth; ``sinks`` run after the
    recorder at every step (a progress bar, a stop check). With ``refit``, the layout it makes for
    the bounds of the estimate and the truth, and each metric's largest value (``Recorder.tops``),
    is sent at the end (the stored one could only know the dead-reckoned path, which can leave the
    map). Returns the landmark errors."""
    filter = filter or filter_for(dataset, config)
    ellipses_every = ellipses_every or default_ellipses_every(dataset)
    recorder = Recorder(
        rec, filter.models, config, ellipse_sigma=ellipse_sigma, substeps=substeps,
        heatmap_every=heatmap_every or default_heatmap_every(dataset.k, len(dataset.records) + 1),
        ellipses_every=ellipses_every,
        history_every=default_history_every(len(dataset.records) + 1),
        landmark_history_every=default_landmark_history_every(dataset, ellipses_every),
    )
    errors = run_filter(filter, dataset, [recorder, *sinks])
    if refit is not None and (frame := recorder.seen.frame()) is not None:
        rec.send_blueprint(refit(frame, recorder.tops))
    return errors
