"""A smoother beside the filter: gtsam's ISAM2 over the same records, one record at a time.

Where the EKF keeps one pose and linearises each step once, the smoother keeps every pose
(``factors``: the same prior, motion and measurement densities) and relinearises the variables
that moved by more than ``RELINEARIZE`` since they were last linearised (every ``SKIP``-th
update, as ISAM2 does by default). At the end, ``relinearise`` iterates Gauss-Newton over the
whole graph until its error stops falling: then it is the batch optimum. Marginals come from
ISAM2's Bayes tree: cheap for the newest pose, a factorisation's worth for every landmark, so
callers ask for those at a cadence. Needs the optional gtsam package.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.filters import FilterConfig
from slamviz.core.models.course import rotation
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Dataset, Record
from slamviz.core.steps import PoseBelief
from slamviz.studies.factors import Factors, pose_vector

RELINEARIZE = 0.1  # ISAM2's relinearisation threshold (its default), in each variable's own units (m, rad)
SKIP = 10  # updates between relinearisation checks (ISAM2's default)
TOLERANCE = 1e-12  # the final Gauss-Newton stops at this relative and absolute error decrease
MAX_ITERATIONS = 50


@dataclass(frozen=True, eq=False)
class SmoothedMap:
    """Every pose (n, 3) and each landmark by id, fully back-substituted (ISAM2's own estimate
    stops where the change is below its wildfire threshold), with the landmarks' marginal covariances (2, 2)
    when asked for."""

    poses: Matrix
    landmarks: dict[int, Vector]
    covariances: dict[int, Matrix] | None


class Smoother:
    """ISAM2 over ``dataset``'s records with ``config``'s noise and prior: ``add`` each record in
    order, then read ``pose`` (the newest) or ``estimate`` (all of it)."""

    def __init__(self, dataset: Dataset, config: FilterConfig) -> None:
        self.factors = Factors(dataset, config.sigmas, config.initial_pose, config.initial_pose_sigmas)
        gtsam = self.factors.gtsam
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(RELINEARIZE)
        params.relinearizeSkip = SKIP
        self.isam = gtsam.ISAM2(params)
        self._update(*self.factors.start())

    def add(self, record: Record) -> None:
        """The factors ``record`` brings, and their new variables, folded in."""
        self._update(*self.factors.add(record, self._pose_at))

    def _update(self, graph, values) -> None:
        self.isam.update(graph, values)
        key = self.factors.X(self.factors.k)
        self._newest = key, self.isam.calculateEstimatePose2(key)  # each estimate costs a back-substitution

    def _pose_at(self, key: int):
        newest, pose = self._newest
        return pose if key == newest else self.isam.calculateEstimatePose2(key)

    def pose(self) -> PoseBelief:
        """The newest pose's estimate and its marginal covariance, in the world frame (gtsam's is
        in the pose's tangent: rotated by blockdiag(Rot(theta), 1))."""
        key, newest = self._newest
        mean = pose_vector(newest)
        J = rotation(mean[2])
        return PoseBelief(mean, J @ self.isam.marginalCovariance(key) @ J.T)

    def estimate(self, marginals: bool = False) -> SmoothedMap:
        """Every pose and placed landmark now; with ``marginals``, each landmark's covariance."""
        values, f = self.isam.calculateBestEstimate(), self.factors
        poses = np.array([pose_vector(values.atPose2(f.X(k))) for k in range(f.k + 1)])
        ids = sorted(f.placed)
        landmarks = {j: np.asarray(values.atPoint2(f.L(j)), dtype=np.float64) for j in ids}
        covariances = {j: self.isam.marginalCovariance(f.L(j)) for j in ids} if marginals else None
        return SmoothedMap(poses, landmarks, covariances)

    def relinearise(self) -> tuple[SmoothedMap, int]:
        """The estimate after Gauss-Newton over the whole graph from the smoother's estimate, to
        convergence, with every landmark's marginal there; and the iterations taken. (ISAM2's own
        forced relinearisation stalls: on the course data at 172.673 against the optimum's
        172.656.)"""
        gtsam, f = self.factors.gtsam, self.factors
        params = gtsam.GaussNewtonParams()
        params.setRelativeErrorTol(TOLERANCE)
        params.setAbsoluteErrorTol(TOLERANCE)
        params.setMaxIterations(MAX_ITERATIONS)
        graph = self.isam.getFactorsUnsafe()
        optimizer = gtsam.GaussNewtonOptimizer(graph, self.isam.calculateBestEstimate(), params)
        values = optimizer.optimize()
        marginals = gtsam.Marginals(graph, values)
        ids = sorted(f.placed)
        poses = np.array([pose_vector(values.atPose2(f.X(k))) for k in range(f.k + 1)])
        landmarks = {j: np.asarray(values.atPoint2(f.L(j)), dtype=np.float64) for j in ids}
        return SmoothedMap(poses, landmarks, {j: marginals.marginalCovariance(f.L(j)) for j in ids}), optimizer.iterations()
