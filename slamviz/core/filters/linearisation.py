"""One correction's linearisation, public: formed once by the engine, consumed by the covariance
update, the compressed form's accumulation and any variant (docs/model.md "Update").

For m landmarks observed with d-component measurements (d = ``len(model.components)``):
H is zero but for each landmark's blocks H_p (d x 3, the pose) and H_l (d x 2, the landmark);
S = H P H^T + blockdiag(Q_i) = L L^T (Cholesky, never inverted). After the correction the engine
adds S, L, W^T = L^-1 H P (the gain's factor: K = W L^-1, P -= W W^T), the whitened innovation
L^-1 nu and the per-landmark results (``corrected``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from slamviz.core.numerics import Matrix, Vector
from slamviz.core.steps import Innovation


@dataclass(frozen=True, eq=False)
class Linearisation:
    """The correction's numbers at the state before it (module docstring)."""

    ids: tuple[int, ...]
    starts: np.ndarray  # (m,): the index in x of each landmark's first coordinate
    z: Matrix  # (m, d)
    z_hat: Matrix  # (m, d)
    nu: Matrix  # (m, d): z - z_hat, angles wrapped
    H_pose: Matrix  # (m, d, 3)
    H_landmark: Matrix  # (m, d, 2)
    Q: Matrix  # (m, d, d): the sensor noise in S
    S: Matrix | None = None  # (dm, dm), once corrected
    L: Matrix | None = None  # (dm, dm): S = L L^T, once corrected
    W_t: Matrix | None = None  # (dm, n): L^-1 H P, once corrected
    white: Vector | None = None  # (dm,): L^-1 nu, once corrected
    innovations: tuple[Innovation, ...] = ()  # once corrected

    @property
    def dim(self) -> int:
        """d, the measurement's components."""
        return self.z.shape[1]

    @property
    def entries(self) -> np.ndarray:
        """The observed landmarks' indices in x, (2m,): each landmark's x then y."""
        return (self.starts[:, None] + np.arange(2)).ravel()

    @property
    def nis(self) -> float:
        """nu^T S^-1 nu = |L^-1 nu|^2 over the stacked innovation (once corrected)."""
        return float(self.white @ self.white)

    def H_times(self, rows: Matrix) -> Matrix:
        """H A (dm, c) for a matrix A laid out as the state (rows = A's rows, e.g. P's or the
        compressed form's Phi), from the pose rows and each landmark's two rows only."""
        m, d = len(self.ids), self.dim
        landmark_rows = rows[self.entries].reshape(m, 2, -1)
        out = self.H_pose.reshape(d * m, 3) @ rows[:3]
        out += np.matmul(self.H_landmark, landmark_rows).reshape(d * m, -1)
        return out

    def corrected(self, S: Matrix, L: Matrix, W_t: Matrix, white: Vector,
                  innovations: tuple[Innovation, ...] = ()) -> Linearisation:
        """This linearisation with what its correction computed (the innovations once P is updated)."""
        return dataclasses.replace(self, S=S, L=L, W_t=W_t, white=white, innovations=innovations)
