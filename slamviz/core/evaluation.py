"""Landmark errors against ground truth (docs/model.md "Evaluation")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.errors import SlamvizError
from slamviz.core.numerics import Matrix
from slamviz.core.records import Truth
from slamviz.core.filters.protocol import Associates, capability
from slamviz.core.steps import State, StateSnapshot


@dataclass(frozen=True, eq=False)
class LandmarkErrors:
    """Per landmark j: estimate l_j, truth g_j, |e| and sqrt(e^T P_jj^-1 e) with e = l_j - g_j
    (NaN where P_jj is not positive definite, as a student's filter may leave it)."""

    ids: tuple[int, ...]
    estimates: Matrix  # (m, 2)
    truth: Matrix  # (m, 2)
    euclidean: np.ndarray  # (m,)
    mahalanobis: np.ndarray  # (m,)
    covariances: Matrix  # (m, 2, 2): each P_jj

    def __repr__(self) -> str:
        return (f"LandmarkErrors(landmarks={len(self.ids)}, mean_euclidean={self.mean_euclidean:.4g}, "
                f"mean_mahalanobis={self.mean_mahalanobis:.4g})")

    @property
    def mean_euclidean(self) -> float:
        return float(np.mean(self.euclidean))

    @property
    def mean_mahalanobis(self) -> float:
        """Over the landmarks whose distance is defined (NaN if there is none)."""
        defined = self.mahalanobis[np.isfinite(self.mahalanobis)]
        return float(np.mean(defined)) if len(defined) else float("nan")

    @property
    def nees_per_dof(self) -> float:
        """mean_j e^T P_jj^-1 e / 2 over the landmarks whose distance is defined: about 1 for a
        consistent estimate (NaN if there is none)."""
        defined = self.mahalanobis[np.isfinite(self.mahalanobis)]
        return float(np.mean(defined**2) / 2) if len(defined) else float("nan")

    @property
    def undefined(self) -> int:
        """Landmarks whose P_jj is not positive definite, so that no Mahalanobis distance exists."""
        return int(np.sum(~np.isfinite(self.mahalanobis)))


def landmark_errors(engine: State, truth: Truth) -> LandmarkErrors | None:
    """Euclidean and Mahalanobis distance of every mapped landmark whose truth is known
    (None when there is none: a log may give true poses but no landmark truth).

    A filter that associates returns itself names its landmarks and says in ``origins`` which true
    landmark each was started from: each true landmark is then compared with the first landmark
    started from it (a duplicate or a landmark started from clutter has no truth to compare)."""
    rows, true_ids = truth_pairs(engine, truth)
    if not rows:
        return None
    state_ids = engine.landmark_ids
    ids = tuple(state_ids[i] for i in rows)
    return errors_of(ids, engine.landmark_means()[rows], engine.landmark_covariances()[rows], truth.positions(true_ids))


def errors_of(ids: tuple[int, ...], estimates: Matrix, covariances: Matrix, true: Matrix) -> LandmarkErrors:
    """The ``LandmarkErrors`` of estimates (m, 2) with covariances (m, 2, 2) against ``true`` (m, 2);
    a ``SlamvizError`` where a distance is beyond double precision."""
    with np.errstate(all="ignore"):  # an overflow is reported below, once
        e = estimates - true
        euclidean = np.hypot(e[:, 0], e[:, 1])  # hypot, not sqrt(x^2 + y^2): no overflow below 1.8e308
        mahalanobis = _mahalanobis(e, covariances)
    if not np.isfinite(euclidean).all() or np.isinf(mahalanobis).any():  # (NaN: no P_jj^-1, said above)
        j = int(np.flatnonzero(~np.isfinite(euclidean) | np.isinf(mahalanobis))[0])
        what = "error" if not np.isfinite(euclidean[j]) else "Mahalanobis distance"
        raise SlamvizError(
            f"the {what} of landmark {ids[j]} from its truth is beyond double precision: estimate "
            f"({_g(estimates[j])}), truth ({_g(true[j])}), sigmas ({_g(np.sqrt(np.diagonal(covariances[j])))})"
        )
    errors = LandmarkErrors(ids, estimates, true, euclidean, mahalanobis, covariances)
    with np.errstate(over="ignore"):
        if np.isinf([errors.mean_euclidean, errors.mean_mahalanobis]).any():
            raise SlamvizError("the mean landmark error is beyond double precision (its sum overflows)")
    return errors


def truth_pairs(engine: State, truth: Truth) -> tuple[list[int], list[int]]:
    """(state rows, true ids) of the landmarks compared with the truth, in the order of the ids."""
    origins = landmark_origins(engine)
    ids = engine.landmark_ids
    pairs: dict[int, int] = {}  # true id -> state row
    for i, j in enumerate(ids):
        true = j if origins is None else origins.get(j)
        if true in truth.landmarks and true not in pairs:
            pairs[true] = i
    order = sorted(pairs.items(), key=lambda item: ids[item[1]])
    return [i for _, i in order], [t for t, _ in order]


def landmark_origins(state: State) -> dict[int, int | None] | None:
    """The label of the return that started each landmark, for a filter that associates returns
    itself (or a snapshot of one); None where the data's ids name the landmarks."""
    if isinstance(state, StateSnapshot):
        return state.origins
    associates = capability(state, Associates)
    return None if associates is None else associates.origins


def _mahalanobis(e: Matrix, P: np.ndarray) -> np.ndarray:
    """sqrt(e_j^T P_j^-1 e_j) for each row e_j of e (m, 2) and 2x2 block P_j of P (m, 2, 2), through
    P_j's Cholesky factor written out (l11 = sqrt(a), l21 = b / l11, l22 = sqrt(c - l21^2));
    NaN where P_j is not positive definite. Call under np.errstate(all="ignore")."""
    a, b, c = P[:, 0, 0], P[:, 1, 0], P[:, 1, 1]
    l11 = np.sqrt(np.where(a > 0, a, np.nan))
    l21 = b / l11
    pivot = c - l21**2
    l22 = np.sqrt(np.where(pivot > 0, pivot, np.nan))
    y1 = e[:, 0] / l11
    return np.hypot(y1, (e[:, 1] - l21 * y1) / l22)


def _g(values: np.ndarray) -> str:
    return ", ".join(f"{v:.3g}" for v in values)
