"""The EKF-SLAM filter: state x, covariance P and the three operations of docs/model.md.

Block operations only, in place: predict touches the 3 pose rows/columns of P (O(k)); a
correction forms H P = (P H^T)^T from the pose and observed landmark rows (O(k m)), factorises S
(Cholesky, never inverted), solves W^T = L^-1 H P in place (BLAS trsm) and subtracts the
symmetric rank-2m term W W^T from P (BLAS syrk). Everything is formed row-wise (2m x n), so the
BLAS calls take it as it lies in memory, with no copy. The state and its views are
``stored.StoredState``'s: only P's lower triangle is kept current (syrk writes one triangle;
mirroring the other would cost more than the update). Nothing corrects with an anchored slot
(``models.anchored``); an observation of one may make it a point where it stands (``_resolve``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from slamviz.core import threads
from slamviz.core.divergence import block_nis, innovation_factor
from slamviz.core.filters.jacobians import Jacobians, jacobians_for
from slamviz.core.filters.linearisation import Linearisation
from slamviz.core.filters.lower import check_room, downdate_lower, solve_lower, symmetric_take
from slamviz.core.filters.protocol import Correction, FilterConfig, filter_repr
from slamviz.core.filters.stored import POSE, StoredState
from slamviz.core.models import Initialiser, Models
from slamviz.core.models.anchored import Anchors
from slamviz.core.models.course import course_models
from slamviz.core.numerics import Matrix, Vector, landmark_blocks, symmetric, wrap
from slamviz.core.records import Measurement, Motion
from slamviz.core.steps import InitStep, Innovation, Placement, PredictStep, StateSnapshot, UpdateStep, frozen


class EkfSlam(StoredState):
    """2D landmark EKF-SLAM with known correspondences (docs/model.md), in the motion and measurement
    ``models`` of the data (``core.models.models_for``; default: the course's, with the
    config's sigmas), its Jacobians where ``jacobians`` says (default: ``config.jacobians``'s
    points, ``filters.jacobians``). It follows the ``Filter`` protocol."""

    def __init__(
        self, config: FilterConfig = FilterConfig(), models: Models | None = None, initialiser: Initialiser | None = None,
        jacobians: Jacobians | None = None,
    ) -> None:
        threads.settle()  # numpy's BLAS on one thread (core.threads), once per process
        self.config = config
        self.models = models or course_models(config.sigmas)
        self._x = np.array(config.initial_pose, dtype=np.float64)
        self._P = np.diag(np.square(config.initial_pose_sigmas)).astype(np.float64)
        self._slot: dict[int, int] = {}
        self._dim = len(self.models.measurement.components)  # d, each measurement's components
        self.initialiser = initialiser or self.models.measurement.initialiser()
        self.jacobians = jacobians or jacobians_for(config.jacobians, config.initial_pose)
        self.G: Matrix = np.eye(3)  # the motion Jacobian the last predict used (the compressed form's Phi takes it)
        # The last update's row maps besides its corrections, which the compressed form's Phi follows: anchors
        # made points (start, F_p, F_a: rows start, start + 1 <- F_p x_pose + F_a them), then slots appended (L_pose).
        self.resolved: list[tuple[int, Matrix, Matrix]] = []
        self.appended: list[Matrix] = []
        self._anchors = self.initialiser if isinstance(self.initialiser, Anchors) else None
        self._shown: tuple[np.ndarray, dict[int, int]] | None = None  # see _view

    def __repr__(self) -> str:
        return filter_repr(self)

    @classmethod
    def holding(
        cls, state: StateSnapshot, config: FilterConfig = FilterConfig(), models: Models | None = None,
        initialiser: Initialiser | None = None, jacobians: Jacobians | None = None,
    ) -> EkfSlam:
        """An engine whose state is a copy of ``state`` (P symmetrised), to take one step from it
        (``initialiser``: the landmarks waiting to be placed, ``jacobians``: the linearisation
        points and their first estimates, both carried on)."""
        engine = cls(config, models, initialiser, jacobians)
        engine._x = np.array(state.x, dtype=np.float64)
        engine._P = symmetric(np.array(state.P, dtype=np.float64))
        engine._slot = {j: 3 + 2 * i for i, j in enumerate(state.landmark_ids)}
        return engine

    def forget(self, landmarks: tuple[int, ...] | list[int]) -> None:
        """Remove ``landmarks`` from the state: their entries of x, their rows and columns of P.
        In covariance form that is their exact marginal (ALGORITHMS.md "Marginalisation")."""
        gone = set(landmarks)
        for j in gone & set(self.anchored):  # an anchor forgotten is no anchor
            self._anchors.resolved(j)
        kept = [j for j in self._slot if j not in gone]
        keep = np.concatenate([np.arange(3), *(self._slot[j] + np.arange(2) for j in kept)]).astype(int)
        self._x = self._x[keep]
        self._P = self._P[np.ix_(keep, keep)]  # rows and columns kept in order: the lower triangle stays lower
        self._slot = {j: 3 + 2 * i for i, j in enumerate(kept)}
        self._shown = None
        self.jacobians.forgot(list(gone))

    # -- the three operations ------------------------------------------------------------
    def initialise(self, measurement: Measurement) -> InitStep:
        """Add the measured landmarks to the state (docs/model.md "Landmark initialisation"), those the
        model's initialiser places now (all of them for a model a single observation inverts).

        Each placed landmark l_i gets the block L_p,i P_pose L_p,i^T + N_i (N_i its placement's
        noise, L_z,i Q_i L_z,i^T when inverted); with ``init_cross_cov="exact"`` also the cross
        terms L_p,i P[pose, :] (pose and existing landmarks) and L_p,i P_pose L_p,j^T (between
        new ones); with ``"zero"`` (the course run) those cross terms start at zero, but for an
        anchor (``models.anchored``): without them its locus would be as uncertain as the prior
        whatever the pose, and no later sighting could make it a point.
        """
        ids = measurement.landmark_ids
        if known := [i for i in ids if i in self._slot]:
            raise ValueError(f"landmarks {known} are already in the state")
        placements = self._place(ids, measurement.z, self.models.measurement.noise(measurement))
        self._augment(placements, exact=self.config.init_cross_cov == "exact" or self._anchors is not None)
        points = tuple(p.landmark for p in placements if p.landmark not in self.anchored)
        return InitStep(measurement, points, self.pose_belief())

    def _place(self, ids, z, Q) -> tuple[Placement, ...]:
        """The initialiser's placements of landmarks ``ids`` (not in the state) from the pose now."""
        if not len(ids):
            return ()
        return self.initialiser.place(self.pose_belief(), tuple(ids), np.asarray(z, dtype=np.float64), Q)

    def _augment(self, placements: tuple[Placement, ...], exact: bool) -> tuple[Placement, ...]:
        """Append the landmarks ``placements`` put at the current pose, their L_p where
        ``jacobians`` says (returned as used); ``exact`` chooses the first-order cross terms over
        zeros (see ``initialise``)."""
        n, m = len(self._x), len(placements)
        if not m:
            return placements
        if self._anchors is None:  # an anchor's G_p is its locus's own (``_check_jacobians``)
            placements = self.jacobians.placing(placements)  # L_p where the Jacobians are evaluated
        P_pose = self._block(POSE)
        check_room(n + 2 * m, m)
        means = np.concatenate([p.mean for p in placements])
        L_pose = np.concatenate([p.L_pose for p in placements])  # (2m, 3)
        sensor_blocks = np.stack([p.noise for p in placements])
        P = np.zeros((n + 2 * m, n + 2 * m))
        P[:n, :n] = self._P
        if exact:
            P[n:, :n] = L_pose @ self._pose_rows()
            new_block = L_pose @ P_pose @ L_pose.T
            diagonal = np.arange(m)
            new_block.reshape(m, 2, m, 2)[diagonal, :, diagonal, :] += sensor_blocks
            P[n:, n:] = symmetric(new_block)
        else:  # only each landmark's own 2x2 block: written in place, no 2m x 2m temporaries
            L = L_pose.reshape(m, 2, 3)
            blocks = L @ P_pose @ np.swapaxes(L, 1, 2) + sensor_blocks
            blocks = 0.5 * (blocks + np.swapaxes(blocks, 1, 2))
            rows = n + 2 * np.arange(m)[:, None, None] + np.arange(2)[None, :, None]
            cols = n + 2 * np.arange(m)[:, None, None] + np.arange(2)[None, None, :]
            P[rows, cols] = blocks
        self._x, self._P = np.concatenate([self._x, means]), P
        for i, placement in enumerate(placements):
            self._slot[placement.landmark] = n + 2 * i
        self.appended += [p.L_pose for p in placements]
        self._shown = None
        return placements

    def _resolve(self, landmark: int, z: Vector, Q: Matrix) -> Placement | None:
        """Make anchor ``landmark`` the point its model finds from it and z (noise Q) observed now,
        when determined (``models.anchored``): x_l = f(a, p, z), its rows of P [F_p F_a] P[(pose,
        a), :], its block those rows' [F_p F_a]^T plus F_z Q F_z^T; in place, O(n). Returns it as
        a Placement (mean l, L_pose F_p, noise F_z Q F_z^T), or None (it stays an anchor)."""
        s, P = self._slot[landmark], self._P
        pose, joint = self.pose_belief(), np.array([0, 1, 2, s, s + 1])
        found = self._anchors.resolve(landmark, self._x[s : s + 2].copy(), pose.mean, symmetric_take(P, joint, joint), z, Q)
        if found is None:
            return None
        l, F_a, F_pose, F_z = found
        rows = F_pose @ self._pose_rows() + F_a @ self._landmark_rows(np.array([s]))
        noise = F_z @ Q @ F_z.T
        block = symmetric(rows[:, POSE] @ F_pose.T + rows[:, s : s + 2] @ F_a.T + noise)
        if not self._anchors.determined(l, block, rows[:, POSE], pose):
            return None
        P[s : s + 2, :s] = rows[:, :s]
        P[s + 2 :, s : s + 2] = rows[:, s + 2 :].T
        P[s : s + 2, s : s + 2] = block
        self._x[s : s + 2] = l
        self._anchors.resolved(landmark)
        self._shown = None
        self.resolved.append((s, F_pose, F_a))
        return Placement(landmark, l, F_pose, noise)

    def predict(self, control: Motion) -> PredictStep:
        """Apply the control (docs/model.md "Motion"), touching only the pose rows/columns of P.

        P_pose,pose' = G P_pose,pose G^T + Rot(theta) R Rot(theta)^T; P_pose,map' = G P_pose,map;
        P_map,map is not touched. G is the model's, or the one ``jacobians`` puts in its place.
        """
        prior = self.pose_belief()
        moved, G, R_world = self.models.motion.move(prior.mean, control)
        self.G = G = self.jacobians.motion(G, prior.mean, moved)
        self._x[POSE] = moved
        self._x[2] = wrap(self._x[2])
        P = self._P
        P[POSE, POSE] = symmetric(G @ self._block(POSE) @ G.T + R_world)
        P[3:, POSE] = P[3:, POSE] @ G.T  # the map-pose block, (G P_pose,map)^T, in the lower triangle
        return PredictStep(control, prior, self.pose_belief())

    def update(self, measurement: Measurement, on_correction: Correction | None = None) -> UpdateStep:
        """Correct with every known landmark the measurement observes (docs/model.md "Update"), then
        add the ones the initialiser places, with exact cross-covariances, from the corrected pose.

        ``sequential``: one landmark after the other in file order, re-linearising in between;
        ``batch``: one stacked update of all of them. ``on_correction`` is called after each
        correction (each landmark in sequential mode) with its ``Linearisation``, while the
        engine holds the state that correction produced.
        """
        prior = self.pose_belief()
        Q = self.models.measurement.noise(measurement)
        observed = list(zip(measurement.landmark_ids, measurement.z, Q))
        anchored = self.anchored
        known = [obs for obs in observed if obs[0] in self._slot and obs[0] not in anchored]
        anchors = [obs for obs in observed if obs[0] in anchored]
        new = [i for i, obs in enumerate(observed) if obs[0] not in self._slot]
        self.resolved, self.appended = [], []
        groups = [known] if self.config.update == "batch" and known else [[obs] for obs in known]
        innovations, nis = (), 0.0
        for group in groups:
            done = self.correct(self.linearise(group), np.diagonal(prior.cov))
            innovations += done.innovations
            nis += done.nis
            if on_correction is not None:
                on_correction(done)
        resolved = tuple(point for obs in anchors if (point := self._resolve(*obs)) is not None)
        ids = measurement.landmark_ids
        placed = self._place([ids[i] for i in new], np.asarray(measurement.z)[new], np.asarray(Q)[new])
        placements = self._augment(placed, exact=True)
        points = resolved + tuple(p for p in placements if p.landmark not in anchored)  # anchored: now with the new
        return UpdateStep(measurement, prior, self.pose_belief(), innovations, nis, self._dim * len(known), points)

    def linearise(self, observed: list[tuple[int, Vector, Matrix]]) -> Linearisation:
        """The linearisation of one correction with the stacked observations ``observed`` of
        (landmark id, z, Q) at the current state: z_hat, the innovation and H's blocks from the
        model (then from where ``jacobians`` says), with the noise. H P, S and its factor are
        ``correct``'s: H P is formed in place there."""
        m, d = len(observed), self._dim
        ids = tuple(j for j, _, _ in observed)
        starts = np.array([self._slot[j] for j in ids])
        z = np.array([zj for _, zj, _ in observed], dtype=np.float64).reshape(m, d)
        landmarks = self._x[(starts[:, None] + np.arange(2)).ravel()].reshape(m, 2)
        model = self.models.measurement
        z_hat, H_pose, H_landmark = model.predict(self._x[POSE].copy(), landmarks)  # (m, d), (m, d, 3), (m, d, 2)
        nu = model.innovation(z, z_hat)
        Q = np.array([Qj for _, _, Qj in observed], dtype=np.float64).reshape(m, d, d)
        return self.jacobians.measurement(Linearisation(ids, starts, z, z_hat, nu, H_pose, H_landmark, Q), model)

    def correct(self, lin: Linearisation, pose_variances: Vector) -> Linearisation:
        """The EKF correction of ``lin`` (from ``linearise`` at this state); ``pose_variances``,
        the pose's before the line's first correction, say the scale S came from when it has no
        Cholesky factor. Returns ``lin`` with S, its factor, W^T and the innovations.

        With S = H P H^T + Q = L L^T (Cholesky) and W^T = L^-1 H P:
        x += W L^-1 nu (= K nu), P -= W W^T (= K S K^T = P - (I - K H) P), NIS = |L^-1 nu|^2.
        Only the pose and observed landmark columns of H are ever formed, all landmarks at once.
        """
        x, P, m, d = self._x, self._P, len(lin.ids), self._dim
        starts, idx = lin.starts, lin.entries
        # H P (= (P H^T)^T, dm x n): H_p times the pose rows, plus each landmark's H_l times its
        # two rows; row-wise, so every later product reads memory in order.
        H_p, n = lin.H_pose.reshape(d * m, 3), len(x)
        HP = H_p @ self._pose_rows()
        HP += np.matmul(lin.H_landmark, self._landmark_rows(starts).reshape(m, 2, n)).reshape(d * m, n)
        # S = H (P H^T) + Q, from the columns of H P at the pose and the observed entries.
        S = H_p @ HP[:, POSE].T + np.matmul(lin.H_landmark, HP[:, idx].T.reshape(m, 2, d * m)).reshape(d * m, d * m)
        diagonal = np.arange(m)
        S.reshape(m, d, m, d)[diagonal, :, diagonal, :] += lin.Q  # + blockdiag(Q_i)
        def scale() -> Vector:  # the variances S comes from, said when it breaks
            return np.concatenate([*(np.diagonal(Q) for Q in lin.Q), np.diagonal(P), pose_variances])

        L = innovation_factor(symmetric(S), (lin.H_pose, lin.H_landmark), lin.z_hat, list(lin.ids), scale)
        W_t = solve_lower(L, HP)  # W^T = L^-1 H P, in HP's memory at scale
        white = solve_lower(L, lin.nu.ravel())
        prior_blocks = landmark_blocks(P, starts)
        x += white @ W_t
        x[2] = wrap(x[2])
        done = lin.corrected(S, L, W_t, white)
        self.update_covariance(done)
        return dataclasses.replace(done, innovations=self._innovations(lin, S, prior_blocks, scale))

    def update_covariance(self, lin: Linearisation) -> None:
        """P -= W W^T (= (I - K H) P), in place on the stored lower triangle (BLAS syrk), for the
        corrected ``lin`` (its W^T = L^-1 H P, S = L L^T, H's blocks and Q). What a variant overrides
        to write P another way (``joseph.py``), through ``stored_P`` and ``set_covariance``."""
        downdate_lower(self._P, lin.W_t)

    def set_covariance(self, P: Matrix) -> None:
        """Make ``P`` (n x n, symmetric, the state's order) the state's covariance."""
        if np.shape(P) != self._P.shape:
            raise ValueError(f"a covariance of shape {np.shape(P)} for a state of {len(self._x)} entries")
        self._P[...] = P

    def _innovations(self, lin: Linearisation, S: Matrix, prior_blocks: Matrix, scale) -> tuple[Innovation, ...]:
        """The per-landmark results of a correction, sharing read-only arrays."""
        m, d = len(lin.ids), self._dim
        S_own = frozen(np.stack([S[d * i : d * i + d, d * i : d * i + d] for i in range(m)]))
        nis = block_nis(S_own, lin.nu, list(lin.ids), scale)
        z, z_hat, nu = frozen(lin.z), frozen(lin.z_hat), frozen(lin.nu)
        posterior = self.pose_belief()
        own, prior = frozen(landmark_blocks(self._P, lin.starts)), frozen(prior_blocks)
        return tuple(
            Innovation(j, z[i], z_hat[i], nu[i], S_own[i], float(nis[i]), posterior, own[i], prior[i])
            for i, j in enumerate(lin.ids)
        )

