"""The full EKF with the Joseph form of the covariance update (docs/model.md "Update"):

    P+ = (I - K H) P (I - K H)^T + K Q K^T,   K = P H^T S^-1 = W L^-1

equal to the engine's P - W W^T in exact arithmetic, and symmetric positive semi-definite by
construction for any gain, where the short form relies on K being the optimal one. It costs
O(n^2 dm) a correction beside the engine's syrk, and a full P: a variant for teaching the two
forms side by side (``--form joseph``), and the filter-variant example of docs/architecture.md.
"""

from __future__ import annotations

import numpy as np

from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.linearisation import Linearisation


class JosephEkf(EkfSlam):
    """``EkfSlam`` whose corrections write P in Joseph form (module docstring)."""

    def update_covariance(self, lin: Linearisation) -> None:
        n, (m, d) = len(self.stored_x), lin.z.shape
        K = np.linalg.solve(lin.L.T, lin.W_t).T  # K = W L^-1: L^T K^T = W^T
        P = self.stored_P()
        A = P - K @ lin.H_times(P)  # (I - K H) P
        KQ = np.einsum("nid,ide->nie", K.reshape(n, m, d), lin.Q).reshape(n, m * d)  # K blockdiag(Q_i)
        self.set_covariance(A - lin.H_times(A.T).T @ K.T + KQ @ K.T)  # A (I - K H)^T + K Q K^T
