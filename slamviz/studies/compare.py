"""The filter against the batch optimum of the same problem: run both, measure their difference.

The EKF keeps one pose and marginalises the past, linearising once at each step; the batch
solution (``slamviz.batch``) re-linearises every pose and landmark until it converges. Where they
part is where the filter's linearisation errors (and its overconfidence) show.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from slamviz.core.evaluation import LandmarkErrors, landmark_errors
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.numerics import Matrix, wrap
from slamviz.core.records import Dataset, Truth
from slamviz.core.run import run_steps
from slamviz.core.steps import PredictStep
from slamviz.studies.batch import BatchSolution, solve_batch

#: The mean of a chi distribution with 2 dof, sqrt(pi / 2): the mean Mahalanobis distance of a
#: 2D error whose covariance is the filter's, were the filter consistent (and the batch exact).
CONSISTENT_MEAN_MAHALANOBIS = float(np.sqrt(np.pi / 2))


@dataclass(frozen=True, eq=False)
class Comparison:
    """Both solutions and the EKF's own uncertainty: its landmarks' errors with the batch
    optimum as the reference (``errors.truth``), and both trajectories."""

    errors: LandmarkErrors
    ekf_poses: Matrix  # (n, 3): the filtered pose at each pose, after its update if it has one
    ekf_seconds: float
    batch: BatchSolution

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


def compare(dataset: Dataset, config: FilterConfig) -> Comparison:
    """Filter ``dataset`` (timed without any sink) and solve it in batch from the same prior."""
    engine = filter_for(dataset, config)
    poses = []
    began = time.perf_counter()
    for step in run_steps(engine, dataset):
        if isinstance(step, PredictStep) or not poses:
            poses.append(step.posterior.mean)  # a new pose
        else:
            poses[-1] = step.posterior.mean  # its update: the filter's last estimate there
    seconds = time.perf_counter() - began
    batch = solve_batch(dataset, config.initial_pose, config.initial_pose_sigmas)
    errors = landmark_errors(engine, Truth(batch.landmarks))  # the Mahalanobis distance under the EKF's P_jj
    return Comparison(errors, np.array(poses), seconds, batch)
