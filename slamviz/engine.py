"""The EKF-SLAM filter: state x, covariance P and the three operations of ../shared/MODEL.md.

Block operations only, in place: predict touches the 3 pose rows/columns of P (O(k)); a
correction forms H P = (P H^T)^T from the pose and observed landmark rows (O(k m)), factorises S
(Cholesky, never inverted), solves W^T = L^-1 H P in place (BLAS trsm) and subtracts the
symmetric rank-2m term W W^T from P (BLAS syrk). Everything is formed row-wise (2m x n), so the
BLAS calls take it as it lies in memory, with no copy.
Only the lower triangle of the stored P is kept current (syrk writes one triangle; mirroring the
other would cost more than the update); ``P`` materialises the exactly symmetric matrix for
readers. Which state slots belong to which landmark is kept in one place (``_slot``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from slamviz.dataset.records import Measurement, Motion
from slamviz.filter_models import Models, course_models
from slamviz.models import Matrix, Vector, wrap
from slamviz.steps import (
    InitStep,
    Innovation,
    PoseBelief,
    PredictStep,
    StateSnapshot,
    UpdateStep,
    frozen,
    landmark_blocks,
)

POSE = slice(0, 3)

UpdateMode = Literal["sequential", "batch"]
CrossCov = Literal["zero", "exact"]
UPDATE_MODES: tuple[UpdateMode, ...] = ("sequential", "batch")
CROSS_COV_MODES: tuple[CrossCov, ...] = ("zero", "exact")


@dataclass(frozen=True)
class Sigmas:
    """Noise standard deviations: motion (x, y, alpha in the robot frame) and sensor (beta, r)."""

    sigma_x: float = 0.25
    sigma_y: float = 0.1
    sigma_alpha: float = 0.1
    sigma_beta: float = 0.01
    sigma_r: float = 0.08

    @property
    def R(self) -> Matrix:
        """Motion noise R = diag(sigma_x^2, sigma_y^2, sigma_alpha^2), robot frame."""
        return np.diag([self.sigma_x, self.sigma_y, self.sigma_alpha]) ** 2

    @property
    def Q(self) -> Matrix:
        """Sensor noise Q = diag(sigma_beta^2, sigma_r^2) for one landmark's (beta, r)."""
        return np.diag([self.sigma_beta, self.sigma_r]) ** 2

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class FilterConfig:
    """Everything that defines a run of the filter; defaults are the course's (MODEL.md "State")."""

    sigmas: Sigmas = Sigmas()
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_pose_sigmas: tuple[float, float, float] = (0.02, 0.02, 0.1)
    update: UpdateMode = "sequential"
    init_cross_cov: CrossCov = "zero"

    def __post_init__(self) -> None:
        if self.update not in UPDATE_MODES:
            raise ValueError(f"update must be one of {UPDATE_MODES}, not {self.update!r}")
        if self.init_cross_cov not in CROSS_COV_MODES:
            raise ValueError(f"init_cross_cov must be one of {CROSS_COV_MODES}")


class EkfSlam:
    """2D landmark EKF-SLAM with known correspondences (MODEL.md), in the motion and measurement
    ``models`` of the data (``filter_models.models_for``; default: the course's, with the
    config's sigmas)."""

    def __init__(self, config: FilterConfig = FilterConfig(), models: Models | None = None) -> None:
        self.config = config
        self.models = models or course_models(config.sigmas)
        self._x = np.array(config.initial_pose, dtype=np.float64)
        self._P = np.diag(np.square(config.initial_pose_sigmas)).astype(np.float64)
        self._slot: dict[int, int] = {}

    # -- read-only views for sinks -------------------------------------------------------
    @property
    def x(self) -> Vector:
        """The state (3 + 2k,), read-only view."""
        return _read_only(self._x)

    @property
    def P(self) -> Matrix:
        """The covariance (3 + 2k, 3 + 2k), exactly symmetric, built from the stored lower
        triangle: a fresh read-only array, O(k^2) (use ``variances`` and
        ``landmark_covariances`` for the cheap parts)."""
        full = _from_lower(self._P)
        full.flags.writeable = False
        return full

    def variances(self) -> Vector:
        """The diagonal of P (3 + 2k,), read-only view."""
        return _read_only(np.diagonal(self._P))

    @property
    def landmark_ids(self) -> tuple[int, ...]:
        """Landmark ids in state order."""
        return tuple(self._slot)

    def slot(self, landmark: int) -> int:
        """Index in x of landmark ``landmark``'s x coordinate (its y follows)."""
        return self._slot[landmark]

    def pose_belief(self) -> PoseBelief:
        return PoseBelief(frozen(self._x[POSE]), frozen(self._block(POSE)))

    def landmark_means(self) -> Matrix:
        """Landmark positions (k, 2) in state order, read-only view."""
        return _read_only(self._x[3:].reshape(-1, 2))

    def landmark_covariances(self) -> Matrix:
        """Each landmark's 2x2 position covariance block, (k, 2, 2), in state order."""
        return landmark_blocks(self._P, 3 + 2 * np.arange(len(self._slot)))

    def snapshot(self) -> StateSnapshot:
        """A copy of the current state that later steps do not change."""
        return StateSnapshot(frozen(self._x), self.P, self.landmark_ids)

    # -- reading the lower-triangle storage ----------------------------------------------
    def _block(self, rows: slice) -> Matrix:
        """The symmetric diagonal block P[rows, rows] (a copy), from its lower triangle."""
        return _from_lower(self._P[rows, rows])

    def _pose_rows(self) -> Matrix:
        """P[pose, :] (3 x n, a copy), from the lower triangle."""
        return np.concatenate([self._block(POSE), self._P[3:, POSE].T], axis=1)

    def _landmark_rows(self, starts: np.ndarray) -> Matrix:
        """P[idx, :] (2m x n, a copy) for the landmarks whose x sits at ``starts``, idx their 2m
        entries, from the lower triangle: each landmark's rows left of its 2x2 block are its own
        two rows, the rest its two columns (read strided, both at once)."""
        P = self._P
        rows = np.empty((2 * len(starts), len(P)))
        for i, s in enumerate(starts):
            pair = rows[2 * i : 2 * i + 2]
            pair[:, :s] = P[s : s + 2, :s]
            pair[:, s:] = P[s:, s : s + 2].T
            pair[1, s] = P[s + 1, s]  # the block's upper entry P[s, s + 1] is stale; mirror it
        return rows

    # -- the three operations ------------------------------------------------------------
    def initialise(self, measurement: Measurement) -> InitStep:
        """Add the measured landmarks to the state (MODEL.md "Landmark initialisation").

        Each new landmark l_i = inverse_measure(pose, z_i) gets the block
        L_p,i P_pose L_p,i^T + L_z,i Q_i L_z,i^T; with ``init_cross_cov="exact"`` also the cross
        terms L_p,i P[pose, :] (pose and existing landmarks) and L_p,i P_pose L_p,j^T (between
        new ones); with ``"zero"`` (the course run) those cross terms start at zero.
        """
        ids = measurement.landmark_ids
        if known := [i for i in ids if i in self._slot]:
            raise ValueError(f"landmarks {known} are already in the state")
        Q = self.models.measurement.noise(measurement)
        self._augment(list(zip(ids, measurement.z, Q)), exact=self.config.init_cross_cov == "exact")
        return InitStep(measurement, ids, self.pose_belief())

    def _augment(self, triples: list[tuple[int, Vector, Matrix]], exact: bool) -> None:
        """Append landmarks initialised from (id, z, Q) ``triples`` at the current pose; ``exact``
        chooses the first-order cross terms over zeros (see ``initialise``)."""
        pose, n, m = self._x[POSE].copy(), len(self._x), len(triples)
        P_pose = self._block(POSE)
        means = np.empty(2 * m)
        L_pose = np.empty((2 * m, 3))
        sensor_part = np.zeros((2 * m, 2 * m))
        for i, (_, z, Q) in enumerate(triples):
            block = slice(2 * i, 2 * i + 2)
            means[block], L_pose[block], L_z = self.models.measurement.initialise(pose, z)
            sensor_part[block, block] = L_z @ Q @ L_z.T
        pose_part = L_pose @ P_pose @ L_pose.T
        if exact:
            cross = L_pose @ self._pose_rows()
        else:
            cross = np.zeros((2 * m, n))
            pose_part = _block_diagonal_part(pose_part)
        new_block = _symmetric(pose_part + sensor_part)

        x = np.concatenate([self._x, means])
        P = np.zeros((n + 2 * m, n + 2 * m))
        P[:n, :n] = self._P
        P[n:, :n] = cross
        P[n:, n:] = new_block
        self._x, self._P = x, P
        for i, (landmark, _, _) in enumerate(triples):
            self._slot[landmark] = n + 2 * i

    def predict(self, control: Motion) -> PredictStep:
        """Apply the control (MODEL.md "Motion"), touching only the pose rows/columns of P.

        P_pose,pose' = G P_pose,pose G^T + Rot(theta) R Rot(theta)^T; P_pose,map' = G P_pose,map;
        P_map,map is not touched.
        """
        prior = self.pose_belief()
        moved, G, R_world = self.models.motion.move(prior.mean, control)
        self._x[POSE] = moved
        self._x[2] = wrap(self._x[2])
        P = self._P
        P[POSE, POSE] = _symmetric(G @ self._block(POSE) @ G.T + R_world)
        P[3:, POSE] = P[3:, POSE] @ G.T  # the map-pose block, (G P_pose,map)^T, in the lower triangle
        return PredictStep(control, prior, self.pose_belief())

    def update(
        self, measurement: Measurement, on_correction: Callable[[tuple[Innovation, ...]], None] | None = None
    ) -> UpdateStep:
        """Correct with every known landmark the measurement observes (MODEL.md "Update"), then
        add the ones seen for the first time, with exact cross-covariances, from the corrected pose.

        ``sequential``: one landmark after the other in file order, re-linearising in between;
        ``batch``: one stacked update of all of them. ``on_correction`` is called after each
        correction (each landmark in sequential mode) with its innovations, while the engine
        holds the state that correction produced.
        """
        prior = self.pose_belief()
        observed = list(zip(measurement.landmark_ids, measurement.z, self.models.measurement.noise(measurement)))
        known = [obs for obs in observed if obs[0] in self._slot]
        new = [obs for obs in observed if obs[0] not in self._slot]
        groups = [known] if self.config.update == "batch" and known else [[obs] for obs in known]
        innovations, nis = (), 0.0
        for group in groups:
            done, group_nis = self._correct(group)
            innovations += done
            nis += group_nis
            if on_correction is not None:
                on_correction(done)
        if new:
            self._augment(new, exact=True)
        initialised = tuple(j for j, _, _ in new)
        return UpdateStep(
            measurement, prior, self.pose_belief(), innovations, nis, 2 * len(known), initialised
        )

    def _correct(self, observed: list[tuple[int, Vector, Matrix]]) -> tuple[tuple[Innovation, ...], float]:
        """One EKF correction with the stacked observations ``observed`` of (landmark id, z, Q).

        With S = H P H^T + Q = L L^T (Cholesky) and W^T = L^-1 H P:
        x += W L^-1 nu (= K nu), P -= W W^T (= K S K^T = P - (I - K H) P), NIS = |L^-1 nu|^2.
        Only the pose and observed landmark columns of H are ever formed, all landmarks at once.
        """
        x, P, m = self._x, self._P, len(observed)
        pose = x[POSE].copy()
        ids = [j for j, _, _ in observed]
        starts = np.array([self._slot[j] for j in ids])
        idx = (starts[:, None] + np.arange(2)).ravel()  # the observed state entries, (2m,)
        z = np.array([zj for _, zj, _ in observed], dtype=np.float64)
        landmarks = x[idx].reshape(m, 2)
        model = self.models.measurement
        z_hat, H_pose, H_landmark = model.predict(pose, landmarks)  # (m, 2), (m, 2, 3), (m, 2, 2)
        nu = model.innovation(z, z_hat).ravel()
        # H P (= (P H^T)^T, 2m x n): H_p times the pose rows, plus each landmark's H_l times its
        # two rows; row-wise, so every later product reads memory in order.
        H_p, n = H_pose.reshape(2 * m, 3), len(x)
        HP = H_p @ self._pose_rows()
        HP += np.matmul(H_landmark, self._landmark_rows(starts).reshape(m, 2, n)).reshape(2 * m, n)
        # S = H (P H^T) + Q, from the columns of H P at the pose and the observed entries.
        S = H_p @ HP[:, POSE].T + np.matmul(H_landmark, HP[:, idx].T.reshape(m, 2, 2 * m)).reshape(2 * m, 2 * m)
        diagonal = np.arange(m)
        S.reshape(m, 2, m, 2)[diagonal, :, diagonal, :] += [Q for _, _, Q in observed]  # + blockdiag(Q_i)
        L = np.linalg.cholesky(_symmetric(S))
        W_t = solve_lower(L, HP)  # W^T = L^-1 H P, in HP's memory at scale
        white = solve_lower(L, nu)
        prior_blocks = landmark_blocks(P, starts)
        x += white @ W_t
        x[2] = wrap(x[2])
        downdate_lower(P, W_t)
        return self._innovations(ids, z, z_hat, nu.reshape(m, 2), S, starts, prior_blocks), float(white @ white)

    def _innovations(self, ids, z, z_hat, nu, S, starts, prior_blocks) -> tuple[Innovation, ...]:
        """The per-landmark results of a correction, sharing read-only arrays."""
        m = len(ids)
        S_own = frozen(np.stack([S[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] for i in range(m)]))
        nis = np.einsum("mi,mi->m", nu, np.linalg.solve(S_own, nu[..., None])[..., 0])
        z, z_hat, nu = frozen(z), frozen(z_hat), frozen(nu)
        posterior = self.pose_belief()
        own, prior = frozen(landmark_blocks(self._P, starts)), frozen(prior_blocks)
        return tuple(
            Innovation(j, z[i], z_hat[i], nu[i], S_own[i], float(nis[i]), posterior, own[i], prior[i])
            for i, j in enumerate(ids)
        )


#: From this state size on, the downdate is BLAS syrk and the triangular solve BLAS trsm, both in
#: place (importing scipy.linalg once, ~0.1 s); below it numpy's W @ W.T (a syrk too, into a
#: temporary) and solve cost less than that import.
SCALE_FROM = 200


TILE = 256  # rows of a tile of P, 512 KB: a tile and its transpose stay in cache


def _from_lower(B: Matrix) -> Matrix:
    """The symmetric matrix whose lower triangle is B's (a new array), tile by tile: each tile
    below the diagonal is copied and written transposed above it while both are in cache."""
    n = len(B)
    out = np.empty_like(B)
    for i in range(0, n, TILE):
        rows = slice(i, i + TILE)
        for j in range(0, i, TILE):
            cols = slice(j, j + TILE)
            out[rows, cols] = B[rows, cols]
            out[cols, rows] = B[rows, cols].T
        diagonal = B[rows, rows]
        out[rows, rows] = np.where(np.tri(len(diagonal), dtype=bool), diagonal, diagonal.T)
    return out


def solve_lower(L: Matrix, B: Matrix) -> Matrix:
    """L^-1 B for lower-triangular L (k x k) and B (k,) or (k x n). At scale (n >= SCALE_FROM),
    BLAS trsm on B^T = B's own memory in Fortran order: B is overwritten, nothing is copied.
    Below, numpy's solve."""
    if B.ndim == 1 or B.shape[1] < SCALE_FROM:
        return np.linalg.solve(L, B)
    from scipy.linalg.blas import dtrsm

    return dtrsm(1.0, L, B.T, side=1, lower=1, trans_a=1, overwrite_b=1).T  # (B^T L^-T)^T


def downdate_lower(P: Matrix, W_t: Matrix) -> None:
    """P -= W W^T on (at least) the lower triangle of C-ordered P, in place, given W^T (MODEL.md
    "Update": (I - K H) P = P - K S K^T = P - W W^T)."""
    if len(P) < SCALE_FROM:
        P -= W_t.T @ W_t
        return
    from scipy.linalg.blas import dsyrk

    # P's C-order lower triangle is the Fortran-order upper triangle of the same memory (P.T);
    # C-ordered W^T is W in Fortran order, so neither is copied.
    dsyrk(-1.0, W_t.T, beta=1.0, c=P.T, overwrite_c=True, trans=0, lower=0)


def _symmetric(M: Matrix) -> Matrix:
    """(M + M^T) / 2: removes the rounding asymmetry of a small product like G P G^T."""
    return 0.5 * (M + M.T)


def _block_diagonal_part(M: Matrix) -> Matrix:
    """M with everything outside its 2x2 diagonal blocks set to zero."""
    m = len(M) // 2
    mask = np.kron(np.eye(m, dtype=bool), np.ones((2, 2), dtype=bool))
    return np.where(mask, M, 0.0)


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view
