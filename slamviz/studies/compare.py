"""The filter against the batch optimum of the same problem: run both, measure their difference.

The EKF keeps one pose and marginalises the past, linearising once at each step; the batch
solution (``studies.batch``) re-linearises every pose and landmark until it converges. Where they
part is where the filter's linearisation errors show; where the EKF's ellipses are smaller than
the optimum's marginals, its overconfidence. Where the data has truth, both are scored against it,
each under its own covariance.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from slamviz.core.evaluation import LandmarkErrors, errors_of, landmark_errors
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.numerics import Matrix, Vector, wrap
from slamviz.core.records import Dataset, Truth
from slamviz.core.run import run_steps
from slamviz.core.steps import PredictStep, State
from slamviz.errors import SlamvizError
from slamviz.studies.batch import BatchSolution, Guess, solve_batch

#: The mean of a chi distribution with 2 dof, sqrt(pi / 2): the mean Mahalanobis distance of a
#: 2D error whose covariance is the filter's. A consistent filter's difference from the optimum
#: has a smaller covariance (about P - Sigma), so it scores at most this; above it, overconfident.
CONSISTENT_MEAN_MAHALANOBIS = float(np.sqrt(np.pi / 2))


@dataclass(frozen=True, eq=False)
class AgainstTruth:
    """Both solutions against the dataset's truth: each one's landmark errors under its own
    covariance (the EKF's P_jj, the optimum's marginals; None without landmark truth) and, where
    the truth has poses, each one's position error at every pose (n,)."""

    ekf: LandmarkErrors | None
    batch: LandmarkErrors | None
    ekf_positions: Vector | None
    batch_positions: Vector | None


@dataclass(frozen=True, eq=False)
class Comparison:
    """Both solutions and the EKF's own uncertainty: its landmarks' errors with the batch
    optimum as the reference (``errors.truth``), both trajectories, and both against the truth
    where the data has it."""

    errors: LandmarkErrors
    ekf_poses: Matrix  # (n, 3): the filtered pose at each pose, after its update if it has one
    ekf_seconds: float
    batch: BatchSolution
    truth: AgainstTruth | None

    @property
    def rms(self) -> float:
        """sqrt(mean_j |e_j|^2), metres, e_j = EKF landmark - batch landmark."""
        return float(np.sqrt(np.mean(self.errors.euclidean**2)))

    @property
    def pose_differences(self) -> Matrix:
        """EKF pose - batch pose at every pose, (n, 3), the heading wrapped."""
        d = self.ekf_poses - self.batch.poses
        d[:, 2] = wrap(d[:, 2])
        return d

    @property
    def ellipse_ratio(self) -> float:
        """The geometric mean over the landmarks of (det P_jj / det Sigma_jj)^(1/4): how large the
        EKF's ellipses are against the optimum's marginals, in length (below 1: overconfident)."""
        P = self.errors.covariances
        Sigma = np.array([self.batch.covariances[j] for j in self.errors.ids])
        return float(np.exp(np.mean(np.log(np.linalg.det(P) / np.linalg.det(Sigma))) / 4))


def compare(dataset: Dataset, config: FilterConfig, tick: Callable[[], object] | None = None) -> Comparison:
    """Filter ``dataset`` (timed without any sink) and solve it in batch from the same prior,
    started from the EKF's poses and map; ``tick()`` after each step of the EKF and each record
    the batch solution adds (a progress bar's count: twice the steps in all)."""
    engine = filter_for(dataset, config)
    poses, steps = [], []  # each pose's filtered mean, and the step that left it
    began = time.perf_counter()
    for index, step in enumerate(run_steps(engine, dataset)):
        if tick is not None:
            tick()
        if isinstance(step, PredictStep) or not poses:
            poses.append(step.posterior.mean)  # a new pose
            steps.append(index)
        else:
            poses[-1] = step.posterior.mean  # its update: the filter's last estimate there
            steps[-1] = index
    seconds = time.perf_counter() - began
    poses = np.array(poses)
    ekf_map = dict(zip(engine.landmark_ids, engine.landmark_means()))
    batch = solve_batch(dataset, config, Guess(poses, ekf_map), tick)
    errors = landmark_errors(engine, Truth(batch.landmarks))  # the Mahalanobis distance under the EKF's P_jj
    if errors is None:
        raise SlamvizError(f"compare: {dataset.path}: the EKF placed none of the landmarks the batch solution has "
                           f"({len(batch.landmarks)}): there is no map to compare")
    truth = None if dataset.truth is None else against_truth(dataset.truth, engine, batch, poses, steps)
    return Comparison(errors, poses, seconds, batch, truth)


def against_truth(truth: Truth, engine: State, batch: BatchSolution, ekf_poses: Matrix, steps: list[int]) -> AgainstTruth:
    """Both solutions against ``truth``, on the landmarks both have (and the truth); the true pose
    of each pose is the one after ``steps[i]``."""
    ekf = dict(zip(engine.landmark_ids, zip(engine.landmark_means(), engine.landmark_covariances())))
    ids = tuple(j for j in sorted(batch.landmarks) if j in truth.landmarks and j in ekf)
    ekf_errors = batch_errors = None
    if ids:
        true = truth.positions(ids)
        ekf_errors = errors_of(ids, np.array([ekf[j][0] for j in ids]), np.array([ekf[j][1] for j in ids]), true)
        batch_errors = errors_of(ids, np.array([batch.landmarks[j] for j in ids]),
                                 np.array([batch.covariances[j] for j in ids]), true)
    if truth.poses is None:
        return AgainstTruth(ekf_errors, batch_errors, None, None)
    true_poses = truth.poses[steps, :2]
    return AgainstTruth(ekf_errors, batch_errors, np.hypot(*(ekf_poses[:, :2] - true_poses).T),
                        np.hypot(*(batch.poses[:, :2] - true_poses).T))
