"""The batch optimum of a relative-pose dataset: the filter's problem as a factor graph (gtsam).

Every pose is a variable, not only the current one: a prior on pose 0 (the filter's initial
belief), one between-factor per odometry record (p_k+1 = p_k (+) delta, noise ``Odometry.cov``)
and one factor per observation with the filter's own measurement model (noise ``Measurement.cov``):
a robot-frame point z = Rot(theta)^T (l - t) (gtsam_unstable's ``DeltaFactor``:
``pose.transformTo(l) - z``), or a range r = |l - t| (``RangeFactor2D``). A point landmark starts
at its first sighting; a range-only one once the ranges so far multilaterate it from the poses so
far (``range_only.multilaterate``), its factors added then.

Solved by Levenberg-Marquardt on a growing prefix: every ``CHUNK`` poses the factors so far are
optimised, started from the last optimum, new poses by composing their odometry and new
landmarks at their first sighting. (One LM run over Victoria Park from dead reckoning stops in
a folded local minimum, with 100 times the error.) Needs the optional gtsam package.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from slamviz.core.models.range_only import RANGE_ONLY, Range, multilaterate
from slamviz.core.models.relative_pose import RELATIVE_POSE
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Dataset, Measurement
from slamviz.dataset.named import EXTRA
from slamviz.errors import SlamvizError

#: The model families the factor graph is written for: relative-pose odometry, robot-frame points
#: or ranges.
MODELS = (RELATIVE_POSE, RANGE_ONLY)

CHUNK = 1000  # poses per growth of the prefix
MAX_ITERATIONS = 100
TOLERANCE = 1e-5  # relative and absolute error decrease at which LM stops


@dataclass(frozen=True, eq=False)
class BatchSolution:
    """The optimum: every pose (n, 3) in record order, each landmark by id, and how it was found
    (``iterations`` summed over the prefixes, ``error`` the final sum of squared whitened errors / 2)."""

    poses: Matrix
    landmarks: dict[int, Vector]
    seconds: float
    iterations: int
    error: float


def import_gtsam():
    """(gtsam, gtsam_unstable), or a one-line ``SlamvizError`` saying how to install them."""
    try:
        import gtsam
        import gtsam_unstable
    except ImportError:
        raise SlamvizError(
            f"the batch solution needs the optional gtsam package (Python >= 3.11); install it with: {EXTRA}"
        ) from None
    return gtsam, gtsam_unstable


def solve_batch(
    dataset: Dataset, initial_pose: tuple[float, float, float], initial_pose_sigmas: tuple[float, float, float]
) -> BatchSolution:
    """Levenberg-Marquardt on the whole trajectory and map of ``dataset`` (see the module's docstring)."""
    gtsam, unstable = import_gtsam()
    X = lambda k: gtsam.symbol("x", k)  # noqa: E731 (gtsam's key names, one letter each)
    L = lambda j: gtsam.symbol("l", j)  # noqa: E731
    began = time.perf_counter()
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    prior = gtsam.noiseModel.Diagonal.Sigmas(np.array(initial_pose_sigmas, dtype=np.float64))
    graph.add(gtsam.PriorFactorPose2(X(0), gtsam.Pose2(*initial_pose), prior))
    values.insert(X(0), gtsam.Pose2(*initial_pose))
    k, iterations = 0, 0
    ranges = dataset.model == RANGE_ONLY.name
    waiting: dict[int, list] = {}  # range-only landmarks without a value yet: their (pose, r, cov)
    for record in (dataset.first, *dataset.records):
        if isinstance(record, Measurement):
            for j, z, cov in zip(record.landmark_ids, record.z, record.cov):
                noise = gtsam.noiseModel.Gaussian.Covariance(np.array(cov))
                if not ranges:
                    graph.add(unstable.DeltaFactor(X(k), L(j), np.array(z), noise))
                    if not values.exists(L(j)):
                        values.insert(L(j), values.atPose2(X(k)).transformFrom(np.array(z)))
                elif values.exists(L(j)):
                    graph.add(gtsam.RangeFactor2D(X(k), L(j), float(z[0]), noise))
                else:
                    waiting.setdefault(j, []).append((k, float(z[0]), noise))
                    _start_range_landmark(gtsam, graph, values, X, L, j, waiting)
            continue
        noise = gtsam.noiseModel.Gaussian.Covariance(np.array(record.cov))
        delta = gtsam.Pose2(*record.delta)
        graph.add(gtsam.BetweenFactorPose2(X(k), X(k + 1), delta, noise))
        values.insert(X(k + 1), values.atPose2(X(k)).compose(delta))
        k += 1
        if k % CHUNK == 0:
            values, done = _levenberg_marquardt(gtsam, graph, values)
            iterations += done
    values, done = _levenberg_marquardt(gtsam, graph, values)
    seconds = time.perf_counter() - began
    poses = np.array([_pose_vector(values.atPose2(X(i))) for i in range(k + 1)])
    ids = sorted({j for r in (dataset.first, *dataset.records) if isinstance(r, Measurement) for j in r.landmark_ids} - set(waiting))
    landmarks = {j: np.asarray(values.atPoint2(L(j)), dtype=np.float64) for j in ids}
    return BatchSolution(poses, landmarks, seconds, iterations + done, graph.error(values))


def _start_range_landmark(gtsam, graph, values, X, L, j: int, waiting: dict[int, list]) -> None:
    """Landmark j's value and its range factors, once its ranges so far multilaterate it."""
    seen = waiting[j]
    if len(seen) < Range.min_observations:
        return
    positions = np.array([[values.atPose2(X(k)).x(), values.atPose2(X(k)).y()] for k, _, _ in seen])
    if (guess := multilaterate(positions, [r for _, r, _ in seen], Range.min_baseline)) is None:
        return
    values.insert(L(j), np.asarray(guess, dtype=np.float64))
    for k, r, noise in waiting.pop(j):
        graph.add(gtsam.RangeFactor2D(X(k), L(j), r, noise))


def _levenberg_marquardt(gtsam, graph, values):
    """(optimum, iterations) of ``graph`` started from ``values``."""
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(MAX_ITERATIONS)
    params.setRelativeErrorTol(TOLERANCE)
    params.setAbsoluteErrorTol(TOLERANCE)
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
    return optimizer.optimize(), optimizer.iterations()


def _pose_vector(pose) -> Vector:
    return np.array([pose.x(), pose.y(), pose.theta()])
