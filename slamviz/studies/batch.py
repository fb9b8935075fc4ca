"""The batch optimum of a dataset: the filter's problem as a factor graph (``factors``), solved
with gtsam's Levenberg-Marquardt.

Every pose is a variable, not only the current one, and every factor is one of the filter's own
densities, so the optimum is the MAP estimate of the filter's model: what the EKF would give if
it could relinearise everything it ever saw.

Solved on a growing prefix: every ``CHUNK`` poses the factors so far are optimised, started from
the last optimum, new poses by composing their odometry and new landmarks at their first sighting,
or, given a ``Guess`` (the EKF's poses and map), there. (One LM run over Victoria Park from dead
reckoning stops in a folded local minimum, with 100 times the error; so does 500 steps of the
course's noise, whose heading drifts by a radian in a hundred steps, unless started from the EKF.) The landmarks' marginal covariances are read from the optimum's information matrix
(``gtsam.Marginals``). Needs the optional gtsam package.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from slamviz.core.filters import FilterConfig
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Dataset, Measurement
from slamviz.errors import SlamvizError
from slamviz.studies.factors import Factors, gtsam_said

CHUNK = 1000  # poses per growth of the prefix
MAX_ITERATIONS = 100
TOLERANCE = 1e-12  # relative and absolute error decrease at which LM stops


@dataclass(frozen=True, eq=False)
class BatchSolution:
    """The optimum: every pose (n, 3) in record order, each landmark by id with its marginal
    covariance (2, 2), and how it was found (``iterations`` summed over the prefixes, ``error``
    the final sum of squared whitened errors / 2)."""

    poses: Matrix
    landmarks: dict[int, Vector]
    covariances: dict[int, Matrix]
    seconds: float
    iterations: int
    error: float


@dataclass(frozen=True, eq=False)
class Guess:
    """Where to start: a pose (3,) for every pose, in record order, and landmarks by id."""

    poses: Matrix
    landmarks: dict[int, Vector]


def solve_batch(
    dataset: Dataset, config: FilterConfig, guess: Guess | None = None, tick: Callable[[], object] | None = None
) -> BatchSolution:
    """Levenberg-Marquardt on the whole trajectory and map of ``dataset``, with ``config``'s
    noise and prior, from ``guess`` where it has a value (see the module's docstring); ``tick()``
    after each record is added (and the prefix up to it solved, every ``CHUNK`` poses)."""
    began = time.perf_counter()
    factors = Factors(dataset, config.sigmas, config.initial_pose, config.initial_pose_sigmas)
    gtsam = factors.gtsam
    graph, values = factors.start()
    iterations = 0
    for record in (dataset.first, *dataset.records):
        new_graph, new_values = factors.add(record, values.atPose2)
        if guess is not None:
            _start_at(guess, factors, new_values)
        graph.push_back(new_graph)
        values.insert(new_values)
        if not isinstance(record, Measurement) and factors.k % CHUNK == 0:
            values, done = _levenberg_marquardt(gtsam, graph, values, dataset.path)
            iterations += done
        if tick is not None:
            tick()
    values, done = _levenberg_marquardt(gtsam, graph, values, dataset.path)
    ids = sorted(factors.placed)
    try:
        marginals = gtsam.Marginals(graph, values)
        covariances = {j: marginals.marginalCovariance(factors.L(j)) for j in ids}
    except RuntimeError as exc:  # an information matrix gtsam can't factorise (sigmas of 1e6 beside 1e-2)
        raise SlamvizError(f"{dataset.path}: the batch optimum's marginals: {gtsam_said(exc)}") from None
    seconds = time.perf_counter() - began
    poses, landmarks = factors.read(values)
    return BatchSolution(poses, landmarks, covariances, seconds, iterations + done, graph.error(values))


def _start_at(guess: Guess, factors: Factors, values) -> None:
    """Replace the first guesses in ``values`` by ``guess``'s, where it has them."""
    for key in values.keys():
        symbol = factors.gtsam.Symbol(key)
        index = symbol.index()
        if chr(symbol.chr()) == "x" and index < len(guess.poses):
            values.update(key, factors.gtsam.Pose2(*guess.poses[index]))
        elif chr(symbol.chr()) == "l" and index in guess.landmarks:
            values.update(key, np.asarray(guess.landmarks[index], dtype=np.float64))


def _levenberg_marquardt(gtsam, graph, values, path: str):
    """(optimum, iterations) of ``graph`` started from ``values`` (a ``SlamvizError`` naming
    ``path`` where gtsam can't solve it)."""
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(MAX_ITERATIONS)
    params.setRelativeErrorTol(TOLERANCE)
    params.setAbsoluteErrorTol(TOLERANCE)
    try:
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        return optimizer.optimize(), optimizer.iterations()
    except RuntimeError as exc:
        raise SlamvizError(f"{path}: the batch solution: {gtsam_said(exc)}") from None
