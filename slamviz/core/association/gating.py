"""Individual compatibility (ALGORITHMS.md): every return's squared Mahalanobis distance to every
landmark, and the chi-square gates they are tested against.

For return i and landmark j: nu_ij = z_i - h_j(x) (angles wrapped by the model), C_ij = H_j P H_j^T
+ Q_i, D^2_ij = nu_ij^T C_ij^-1 nu_ij. H_j touches only the pose and landmark j, so H_j P H_j^T is
formed from P_rr, P_rj and P_jj alone: O(1) per landmark, all landmarks at once. ``within_reach``
keeps the pairs formed to the landmarks some return could pass a gate of (a k-d tree), so a scan
costs what its gates allow, not returns x map.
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

    def take(self, columns: Matrix) -> Prediction:
        """The prediction of the landmarks ``columns`` only."""
        return Prediction(self.z_hat[columns], self.H_pose[columns], self.H_landmark[columns], self.HPH[columns])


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


def within_reach(model: MeasurementModel, z: Matrix, Q: Matrix, prediction: Prediction, threshold: float) -> Matrix:
    """The landmarks (indices into ``prediction``) that some return may be within ``threshold`` of.

    For C symmetric positive definite, nu^T C^-1 nu >= nu_k^2 / C_kk for every entry k, so return i
    cannot pass landmark j's gate when |nu_ijk| > w_jk = sqrt(threshold (HPH_j,kk + max_i Q_i,kk))
    for some k. A k-d tree of the returns, each entry scaled by s_k (angles on their circle: a
    periodic box), answers each landmark's box, inside Chebyshev radius max_k w_jk / s_k, in
    O((m + n) log m + pairs) instead of m n."""
    n = len(prediction.z_hat)
    if n == 0 or len(z) == 0:
        return np.zeros(0, dtype=np.intp)
    Q_kk = np.diagonal(Q, axis1=1, axis2=2).max(axis=0)
    w = np.sqrt(threshold * (np.diagonal(prediction.HPH, axis1=1, axis2=2) + Q_kk))  # (n, k)
    scale = np.maximum(np.median(w, axis=0), 1e-12)
    with np.errstate(over="ignore", invalid="ignore"):  # a huge but finite entry (1.7e308) overflows here
        returns, predicted = np.asarray(z, dtype=np.float64) / scale, prediction.z_hat / scale
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(returns)) and np.all(np.isfinite(predicted))):
        return np.arange(n)  # nothing to bound by: every landmark is judged
    angle = np.array([is_angle for _, is_angle in model.components])
    box = np.where(angle, 2 * np.pi / scale, 0.0)  # 0: not periodic
    for points in (returns, predicted):  # onto [0, box): a tiny negative's remainder can round to box itself
        points[:, angle] %= box[angle]
        points[:, angle] = np.where(points[:, angle] >= box[angle], 0.0, points[:, angle])
    radius = (w / scale).max(axis=1)
    from scipy.spatial import cKDTree  # here: association needs it, play's start-up does not (0.2 s)

    counts = cKDTree(returns, boxsize=box).query_ball_point(predicted, r=radius, p=np.inf, return_length=True)
    return np.flatnonzero(counts)
