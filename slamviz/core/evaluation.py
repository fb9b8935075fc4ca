"""Landmark errors against ground truth (../shared/MODEL.md "Evaluation")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.numerics import Matrix
from slamviz.core.records import Truth
from slamviz.core.steps import State


@dataclass(frozen=True, eq=False)
class LandmarkErrors:
    """Per landmark j: estimate l_j, truth g_j, |e| and sqrt(e^T P_jj^-1 e) with e = l_j - g_j."""

    ids: tuple[int, ...]
    estimates: Matrix  # (m, 2)
    truth: Matrix  # (m, 2)
    euclidean: np.ndarray  # (m,)
    mahalanobis: np.ndarray  # (m,)
    covariances: Matrix  # (m, 2, 2): each P_jj

    @property
    def mean_euclidean(self) -> float:
        return float(np.mean(self.euclidean))

    @property
    def mean_mahalanobis(self) -> float:
        return float(np.mean(self.mahalanobis))


def landmark_errors(engine: State, truth: Truth) -> LandmarkErrors | None:
    """Euclidean and Mahalanobis distance of every mapped landmark whose truth is known
    (None when there is none: a log may give true poses but no landmark truth)."""
    order = sorted((j, i) for i, j in enumerate(engine.landmark_ids) if j in truth.landmarks)
    if not order:
        return None
    order = [(i, j) for j, i in order]
    rows = [i for i, _ in order]
    ids = tuple(j for _, j in order)
    estimates = engine.landmark_means()[rows]
    covariances = engine.landmark_covariances()[rows]
    true = truth.positions(ids)
    e = estimates - true
    euclidean = np.linalg.norm(e, axis=1)
    mahalanobis = np.array([np.sqrt(e_j @ np.linalg.solve(P_jj, e_j)) for e_j, P_jj in zip(e, covariances)])
    return LandmarkErrors(ids, estimates, true, euclidean, mahalanobis, covariances)
