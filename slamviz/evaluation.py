"""Landmark errors against ground truth (../shared/MODEL.md "Evaluation")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.models import Matrix


@dataclass(frozen=True, eq=False)
class LandmarkErrors:
    """Per landmark j: estimate l_j, truth g_j, |e| and sqrt(e^T P_jj^-1 e) with e = l_j - g_j."""

    estimates: Matrix  # (k, 2)
    truth: Matrix  # (k, 2)
    euclidean: np.ndarray  # (k,)
    mahalanobis: np.ndarray  # (k,)

    @property
    def mean_euclidean(self) -> float:
        return float(np.mean(self.euclidean))

    @property
    def mean_mahalanobis(self) -> float:
        return float(np.mean(self.mahalanobis))


def landmark_errors(estimates: Matrix, covariances: Matrix, truth: Matrix) -> LandmarkErrors:
    """Euclidean and Mahalanobis distances of each landmark estimate (k, 2) with blocks (k, 2, 2)."""
    e = np.asarray(estimates) - np.asarray(truth)
    euclidean = np.linalg.norm(e, axis=1)
    mahalanobis = np.array(
        [np.sqrt(e_j @ np.linalg.solve(P_jj, e_j)) for e_j, P_jj in zip(e, covariances)]
    )
    return LandmarkErrors(np.array(estimates), np.array(truth), euclidean, mahalanobis)
