"""Delayed initialisation (ALGORITHMS.md "Range-only and bearing-only landmarks"): a landmark one
observation can't fix waits, its observations kept with the pose belief each was taken from, until
they determine it; then it is placed from the pose now.

Once a landmark has ``min_observations`` and the model's ``guess`` finds a first position l from
them (a multilateration, a triangulation; None while the geometry is degenerate), Gauss-Newton on
all of them refines it:

    l <- l + (J^T N^-1 J)^-1 J^T N^-1 r,   r_k = innovation(z_k, h(p_k, l)),   J_k = H_l(p_k, l),
    N_k = Q_k + H_p,k dP_k H_p,k^T,        C = (J^T N^-1 J)^-1

with p_k the mean of the pose observation k was taken from and dP_k = P_pose(now) - P_pose(k)
(its negative eigenvalues dropped), standing for that pose's uncertainty relative to the pose now.
The model then places the landmark from the pose now (``complete``): the components its
observation measures from the observation now, with their noise, the others from the fit, with
its variance (a range's direction, a bearing's depth); the two taken as independent, and the
observations used to place it are not used again as corrections. This is first order and ignores
that landmarks placed together share the odometry between their observations: placing bearing-only
landmarks so was in the NEES band at 7% of steps (docs/models.md), hence ``anchored`` for them.

A fit is accepted when Gauss-Newton converged and sum r_k^T N_k^-1 r_k is below the chi-square
quantile ``CONSISTENT`` of d K - 2 degrees (else the oldest observation is dropped and the
landmark waits for more: an outlier ages out), and when it is determined: its largest standard
deviation at most ``SPREAD`` of its distance from the robot (else it waits for more parallax).
At most ``window`` observations are kept, the newest.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol

import numpy as np

from slamviz.core.models.course import inverse_measure, inverse_measure_jacobians
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.stats import chi2_quantile
from slamviz.core.steps import Placement, PoseBelief

CONSISTENT = 0.999
ITERATIONS = 20
SPREAD = 0.05  # placed once the fit's largest standard deviation is at most this share of its distance


class Guessing(Protocol):
    """A measurement model whose landmarks a set of ``min_observations`` or more fixes (``guess``)."""

    min_observations: int

    def predict(self, pose: Vector, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]: ...

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix: ...

    def guess(self, poses: Matrix, z: Matrix) -> Vector | None:
        """A first position (2,) of the landmark observed at z (K, d) from poses (K, 3), or None."""
        ...


class Completing(Guessing, Protocol):
    """A ``Guessing`` model that places a fitted landmark from the pose now (``Delayed``)."""

    def complete(self, landmark: int, pose: Vector, z: Vector, Q: Matrix, l: Vector, C: Matrix) -> Placement:
        """The placement from ``pose`` of a landmark observed at z (noise Q) there and fitted at l
        with covariance C: the components z measures from z, the others from the fit."""
        ...


def polar_placement(
    landmark: int, t: Vector, phi: float, rho: float, var_phi: float, var_rho: float, turns_with_heading: bool
) -> Placement:
    """l = t + rho (cos phi, sin phi), phi and rho independent with variances var_phi, var_rho: the
    course model's landmark initialisation (docs/model.md) from a range rho and a bearing phi - theta,
    noise L_z diag(var_phi, var_rho) L_z^T; L_p as there when phi is measured from the heading (a
    bearing), without its heading column when phi is a direction in the world (a range's)."""
    heading = t[2] if turns_with_heading else 0.0
    at, z = np.array([t[0], t[1], heading]), np.array([phi - heading, rho])
    L_pose, L_z = inverse_measure_jacobians(at, z)
    if not turns_with_heading:
        L_pose[:, 2] = 0.0
    return Placement(landmark, inverse_measure(at, z), L_pose, L_z @ np.diag([var_phi, var_rho]) @ L_z.T)


@lru_cache(maxsize=256)
def _consistent(dof: int) -> float:
    return chi2_quantile(CONSISTENT, dof)


class Delayed:
    """The landmarks waiting, each with its (pose mean, pose covariance, z, Q) observations."""

    def __init__(self, model: Completing, min_observations: int, window: int = 40) -> None:
        self.model = model
        self.min_observations = min_observations
        self.window = window
        self._kept: dict[int, list[tuple[Vector, Matrix, Vector, Matrix]]] = {}

    def waiting(self) -> dict[int, int]:
        return {j: len(seen) for j, seen in self._kept.items()}

    def place(self, pose: PoseBelief, ids: tuple[int, ...], z: Matrix, Q: Matrix) -> tuple[Placement, ...]:
        placements = []
        for j, z_j, Q_j in zip(ids, z, Q):
            seen = self._kept.setdefault(j, [])
            seen.append((pose.mean, pose.cov, np.asarray(z_j, dtype=np.float64), np.asarray(Q_j, dtype=np.float64)))
            del seen[: -self.window]
            if len(seen) >= self.min_observations and (placed := self._fit(j, seen, pose)) is not None:
                placements.append(placed)
                del self._kept[j]
        return tuple(placements)

    def _fit(self, landmark: int, seen: list, pose: PoseBelief) -> Placement | None:
        """The placement from ``seen`` (module docstring), or None (the oldest dropped when the fit
        is inconsistent)."""
        poses = np.array([p for p, *_ in seen])
        z = np.array([z_k for _, _, z_k, _ in seen])
        l = self.model.guess(poses, z)
        if l is None:
            return None
        N_inv = np.linalg.inv(np.array([self._noise(p_k, P_k, Q_k, pose.cov, l) for p_k, P_k, _, Q_k in seen]))
        if not np.isfinite(N_inv).all():
            return None  # noise too small for double precision (a variance of 1e-320): nothing to weigh by
        for _ in range(ITERATIONS):
            r, J = self._residuals(poses, z, l)
            information = np.einsum("kdi,kde,kej->ij", J, N_inv, J)
            if not np.isfinite(information).all():
                return None
            step = np.linalg.lstsq(information, np.einsum("kdi,kde,ke->i", J, N_inv, r), rcond=None)[0]
            l = l + step
            if not np.all(np.isfinite(l)):
                return None
            if np.hypot(*step) < 1e-6:
                break
        else:
            return None
        r, J = self._residuals(poses, z, l)
        information = np.einsum("kdi,kde,kej->ij", J, N_inv, J)
        dof = r.size - 2
        if np.linalg.cond(information) > 1e12 or np.einsum("kd,kde,ke->", r, N_inv, r) > _consistent(max(dof, 1)):
            del seen[0]
            return None
        C = np.linalg.inv(information)
        if np.sqrt(np.linalg.eigvalsh(C)[-1]) > SPREAD * np.hypot(*(l - pose.mean[:2])):
            return None  # consistent but not yet determined: wait for more parallax or baseline
        _, _, z_now, Q_now = seen[-1]
        return self.model.complete(landmark, pose.mean, z_now, Q_now, l, 0.5 * (C + C.T))

    def _residuals(self, poses: Matrix, z: Matrix, l: Vector) -> tuple[Matrix, Matrix]:
        """r_k = innovation(z_k, h(p_k, l)) (K, d) and J_k = H_l(p_k, l) (K, d, 2)."""
        rows = [self.model.predict(p, l[None]) for p in poses]
        z_hat = np.concatenate([row[0] for row in rows])
        J = np.concatenate([row[2] for row in rows])
        return self.model.innovation(z, z_hat), J

    def _noise(self, p_k: Vector, P_k: Matrix, Q_k: Matrix, P_now: Matrix, l: Vector) -> Matrix:
        """N_k = Q_k + H_p,k dP_k H_p,k^T, dP_k = P_now - P_k with negative eigenvalues dropped."""
        w, V = np.linalg.eigh(0.5 * ((P_now - P_k) + (P_now - P_k).T))
        dP = (V * np.maximum(w, 0.0)) @ V.T
        H_pose = self.model.predict(p_k, l[None])[1][0]
        return Q_k + H_pose @ dP @ H_pose.T
