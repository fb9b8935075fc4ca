"""The filter against the batch optimum of the same problem: run both, measure their difference.

The EKF keeps one pose and marginalises the past, linearising once at each step; the batch
solution (``slamviz.batch``) re-linearises every pose and landmark until it converges. Where they
part is where the filter's linearisation errors (and its overconfidence) show.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from slamviz.batch import BatchSolution, solve_batch
from slamviz.dataset.records import Dataset
from slamviz.engine import FilterConfig
from slamviz.models import Matrix, Vector, wrap
from slamviz.runner import engine_for, run_steps
from slamviz.steps import PredictStep

#: The mean of a chi distribution with 2 dof, sqrt(pi / 2): the mean Mahalanobis distance of a
#: 2D error whose covariance is the filter's, were the filter consistent (and the batch exact).
CONSISTENT_MEAN_MAHALANOBIS = float(np.sqrt(np.pi / 2))


@dataclass(frozen=True, eq=False)
class Comparison:
    """Both solutions, landmarks in the filter's state order, and the EKF's own uncertainty."""

    ids: tuple[int, ...]
    ekf_landmarks: Matrix  # (m, 2)
    ekf_covariances: Matrix  # (m, 2, 2)
    ekf_poses: Matrix  # (n, 3): the filtered pose at each pose, after its update if it has one
    ekf_seconds: float
    batch: BatchSolution

    @property
    def batch_landmarks(self) -> Matrix:
        return np.array([self.batch.landmarks[j] for j in self.ids]).reshape(-1, 2)

    @property
    def differences(self) -> Matrix:
        """e_j = EKF landmark - batch landmark, (m, 2)."""
        return self.ekf_landmarks - self.batch_landmarks

    @property
    def distances(self) -> Vector:
        return np.linalg.norm(self.differences, axis=1)

    @property
    def rms(self) -> float:
        """sqrt(mean_j |e_j|^2), metres."""
        return float(np.sqrt(np.mean(self.distances**2)))

    @property
    def mahalanobis(self) -> Vector:
        """sqrt(e_j^T P_jj^-1 e_j) with P_jj the EKF's block: how surprised the filter should be."""
        e = self.differences
        return np.sqrt(np.einsum("mi,mi->m", e, np.linalg.solve(self.ekf_covariances, e[..., None])[..., 0]))

    @property
    def pose_differences(self) -> Matrix:
        """EKF pose - batch pose at every pose, (n, 3), the heading wrapped."""
        d = self.ekf_poses - self.batch.poses
        d[:, 2] = wrap(d[:, 2])
        return d


def compare(dataset: Dataset, config: FilterConfig) -> Comparison:
    """Filter ``dataset`` (timed without any sink) and solve it in batch from the same prior."""
    engine = engine_for(dataset, config)
    poses = []
    began = time.perf_counter()
    for step in run_steps(engine, dataset):
        if isinstance(step, PredictStep) or not poses:
            poses.append(step.posterior.mean)  # a new pose
        else:
            poses[-1] = step.posterior.mean  # its update: the filter's last estimate there
    seconds = time.perf_counter() - began
    batch = solve_batch(dataset, config.initial_pose, config.initial_pose_sigmas)
    return Comparison(
        engine.landmark_ids, engine.landmark_means().copy(), engine.landmark_covariances(), np.array(poses),
        seconds, batch,
    )
