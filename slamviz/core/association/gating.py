"""Individual compatibility (ALGORITHMS.md): every return's squared Mahalanobis distance to every
landmark, and the chi-square gates they are tested against.

For return i and landmark j: nu_ij = z_i - h_j(x) (angles wrapped by the model), C_ij = H_j P H_j^T
+ Q_i, D^2_ij = nu_ij^T C_ij^-1 nu_ij. H_j touches only the pose and landmark j, so H_j P H_j^T is
formed from P_rr, P_rj and P_jj alone: O(1) per landmark, all landmarks at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from slamviz.core.models import MeasurementModel
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.stats import chi2_quantile


@lru_cache(maxsize=4096)
def chi2_gate(probability: float, dof: int) -> float:
    """The chi-square quantile a squared Mahalanobis distance of ``dof`` degrees is tested against."""
    return chi2_quantile(probability, dof)


@dataclass(frozen=True, eq=False)
class Prediction:
    """What the filter expects of every landmark: z_hat (n, 2), H_pose (n, 2, 3), H_landmark
    (n, 2, 2) and the innovation covariance without sensor noise, H_j P H_j^T (n, 2, 2)."""

    z_hat: Matrix
    H_pose: Matrix
    H_landmark: Matrix
    HPH: Matrix


def predict_all(model: MeasurementModel, pose: Vector, landmarks: Matrix, pose_rows: Matrix, blocks: Matrix) -> Prediction:
    """``Prediction`` of every landmark from the pose, the landmark means (n, 2), P's pose rows
    (3, 3 + 2n) and each landmark's block P_jj (n, 2, 2):
    H_j P H_j^T = Hp P_rr Hp^T + Hp P_rj Hl^T + (Hp P_rj Hl^T)^T + Hl P_jj Hl^T."""
    n = len(landmarks)
    z_hat, H_pose, H_landmark = model.predict(pose, landmarks)
    z_hat, H_pose, H_landmark = (np.reshape(a, (n, 2, -1)) for a in (z_hat, H_pose, H_landmark))
    P_rr = pose_rows[:, :3]
    P_rj = pose_rows[:, 3:].reshape(3, n, 2).transpose(1, 0, 2)  # (n, 3, 2)
    cross = H_pose @ P_rj @ np.swapaxes(H_landmark, 1, 2)
    HPH = H_pose @ P_rr @ np.swapaxes(H_pose, 1, 2) + cross + np.swapaxes(cross, 1, 2)
    HPH += H_landmark @ blocks @ np.swapaxes(H_landmark, 1, 2)
    return Prediction(z_hat.reshape(n, 2), H_pose, H_landmark, HPH)


def distances(model: MeasurementModel, z: Matrix, Q: Matrix, prediction: Prediction) -> tuple[Matrix, Matrix]:
    """(D2, nu): D^2_ij (m, n) and nu_ij (m, n, 2) for returns z (m, 2) with noise Q (m, 2, 2).
    C_ij is 2x2, inverted in closed form; a C_ij that is not positive definite gives D^2 = inf."""
    m, n = len(z), len(prediction.z_hat)
    nu = model.innovation(
        np.broadcast_to(z[:, None, :], (m, n, 2)).reshape(-1, 2),
        np.broadcast_to(prediction.z_hat[None], (m, n, 2)).reshape(-1, 2),
    ).reshape(m, n, 2)
    C = prediction.HPH[None] + np.asarray(Q)[:, None]  # (m, n, 2, 2)
    a, b, d = C[..., 0, 0], 0.5 * (C[..., 0, 1] + C[..., 1, 0]), C[..., 1, 1]
    det = a * d - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        D2 = (d * nu[..., 0] ** 2 - 2 * b * nu[..., 0] * nu[..., 1] + a * nu[..., 1] ** 2) / det
    D2 = np.where((det > 0) & (a > 0) & np.isfinite(D2), D2, np.inf)
    return D2, nu
