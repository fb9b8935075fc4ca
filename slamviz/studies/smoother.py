"""A smoother beside the filter: gtsam's ISAM2 over the same records, one record at a time.

Where the EKF keeps one pose and linearises each step once, the smoother keeps every pose
(``factors``: the same prior, motion and measurement densities) and relinearises the variables
that moved by more than ``RELINEARIZE`` since they were last linearised (every ``SKIP``-th
update, as ISAM2 does by default). At the end, ``relinearise`` iterates Levenberg-Marquardt over
the whole graph until its error stops falling: then it is the batch optimum. Marginals come from
ISAM2's Bayes tree: cheap for the newest pose, a factorisation's worth for every landmark, so
callers ask for those at a cadence. Needs the optional gtsam package.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.filters import FilterConfig
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Dataset, Record
from slamviz.core.steps import PoseBelief
from slamviz.core.models.protocols import Invertible
from slamviz.errors import SlamvizError
from slamviz.studies.factors import Factors, gtsam_said, pose_vector, world_covariance

RELINEARIZE = 0.1  # ISAM2's relinearisation threshold (its default), in each variable's own units (m, rad)
SKIP = 10  # updates between relinearisation checks (ISAM2's default)
TOLERANCE = 1e-12  # the final solve stops at this relative and absolute error decrease
MAX_ITERATIONS = 50


@dataclass(frozen=True, eq=False)
class SmoothedMap:
    """Every pose (n, 3) and each landmark by id, fully back-substituted (ISAM2's own estimate
    stops where the change is below its wildfire threshold), with the landmarks' marginal
    covariances (2, 2) when asked for."""

    poses: Matrix
    landmarks: dict[int, Vector]
    covariances: dict[int, Matrix] | None
    pose_cov: Matrix | None = None  # the newest pose's marginal, world frame, where computed


class Smoother:
    """ISAM2 over ``dataset``'s records with ``config``'s noise and prior: ``add`` each record in
    order, then read ``pose`` (the newest) or ``estimate`` (all of it)."""

    def __init__(self, dataset: Dataset, config: FilterConfig) -> None:
        self.factors = Factors(dataset, config.sigmas, config.initial_pose, config.initial_pose_sigmas)
        self.path = dataset.path
        gtsam = self.factors.gtsam
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(RELINEARIZE)
        params.relinearizeSkip = SKIP
        if not isinstance(self.factors.measurement, Invertible):
            # A landmark a few rays or ranges start can be barely determined at first: Cholesky
            # stops on its near-singular block ("indeterminate linear system"), QR solves it.
            params.setFactorization("QR")
        self.isam = gtsam.ISAM2(params)
        self._update(*self.factors.start())

    def add(self, record: Record) -> None:
        """The factors ``record`` brings, and their new variables, folded in (a ``SlamvizError``
        naming the record's line where gtsam can't)."""
        try:
            self._update(*self.factors.add(record, self._pose_at))
        except RuntimeError as exc:
            raise SlamvizError(f"{self.path}:{record.line}: the smoother (ISAM2) can't take this line: {gtsam_said(exc)}") from None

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
        return PoseBelief(mean, world_covariance(mean, self.isam.marginalCovariance(key)))

    def estimate(self, marginals: bool = False) -> SmoothedMap:
        """Every pose and placed landmark now; with ``marginals``, each landmark's covariance."""
        f = self.factors
        poses, landmarks = f.read(self.isam.calculateBestEstimate())
        covariances = {j: self.isam.marginalCovariance(f.L(j)) for j in landmarks} if marginals else None
        return SmoothedMap(poses, landmarks, covariances)

    def relinearise(self) -> tuple[SmoothedMap, int, bool]:
        """The estimate after Levenberg-Marquardt over the whole graph from the smoother's estimate,
        to convergence, with the newest pose's and every landmark's marginal there (or, where
        Cholesky can't factorise the graph there, ISAM2's last QR marginals); and the
        iterations taken; and whether it converged (within ``MAX_ITERATIONS``, every value
        finite: a bearing-only landmark started from a few rays can leave ISAM2 too far off).
        (ISAM2's own forced relinearisation stalls: on the course data at 172.673 against the
        optimum's 172.656; plain Gauss-Newton can climb on a bearing-only graph.)"""
        gtsam, f = self.factors.gtsam, self.factors
        params = gtsam.LevenbergMarquardtParams()
        params.setRelativeErrorTol(TOLERANCE)
        params.setAbsoluteErrorTol(TOLERANCE)
        params.setMaxIterations(MAX_ITERATIONS)
        graph = self.isam.getFactorsUnsafe()
        try:
            optimizer = gtsam.LevenbergMarquardtOptimizer(graph, self.isam.calculateBestEstimate(), params)
            values = optimizer.optimize()
        except RuntimeError as exc:
            raise SlamvizError(f"{self.path}: the smoother's final solve: {gtsam_said(exc)}") from None
        poses, landmarks = f.read(values)
        try:
            marginal = gtsam.Marginals(graph, values).marginalCovariance
        except RuntimeError:  # Cholesky on a barely determined landmark (bearing-only): ISAM2's QR marginals
            marginal = self.isam.marginalCovariance
        pose_cov = world_covariance(poses[-1], marginal(f.X(f.k)))
        covariances = {j: marginal(f.L(j)) for j in landmarks}
        iterations = optimizer.iterations()
        finite = np.isfinite(poses).all() and all(np.isfinite(l).all() for l in landmarks.values())
        return SmoothedMap(poses, landmarks, covariances, pose_cov), iterations, bool(finite and iterations < MAX_ITERATIONS)
