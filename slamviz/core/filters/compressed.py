"""The compressed EKF (Guivant & Nebot, IEEE T-RA 17(3), 2001; ../shared/ALGORITHMS.md): exact
local-region updates, the rest of the map brought up to date in one global update.

The state splits into A (the pose and the landmarks near the robot, held by an ``EkfSlam`` of its
own) and B (the rest: x_B, P_BB, and P_AB at the phase's start). While the robot stays in the
region only x_A and P_AA are updated; three matrices, from Phi = I, Psi = 0, theta = 0 at the
phase's start, accumulate what B needs:

    predict:       Phi <- J_A Phi                      (only the pose rows: J_A = blkdiag(G, I))
    correction:    M = H_A Phi;  Psi += M^T S^-1 M;  theta += M^T S^-1 nu;  Phi -= W_A M
    new landmark:  Phi gains the rows L_pose Phi[pose]  (P_yB = L_pose P_pose,B)
    anchor made a point (``models.anchored``): its rows <- F_p Phi[pose] + F_a its rows

and the global update applies them: P_AB = Phi P_AB0, P_BB = P_BB0 - P_AB0^T Psi P_AB0 (one
symmetric rank-n_A downdate, in place), x_B = x_B0 + P_AB0^T theta. No Jacobian involves x_B, so
the result equals the full EKF exactly, nonlinear models included. S is factorised (Cholesky),
never inverted.

The global update runs when the robot leaves its region, when a B landmark is observed, at the end
of a run (``settle``) and when a reader asks for the whole P. During a phase ``x`` and the A part
of every view are exact; B's covariances (``variances``, ``landmark_covariances``) are those of
the last global update, which is what the recording draws dimmer. Anchors stay in A until they
are points; A's rows (Phi's, P_AB0's) are its stored ones, anchors included.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.jacobians import Jacobians, jacobians_for
from slamviz.core.filters.linearisation import Linearisation
from slamviz.core.filters.lower import downdate_lower, read_only_view, solve_lower, symmetric_take
from slamviz.core.filters.partition import Partitioned, entries, gather_into
from slamviz.core.filters.protocol import Correction, FilterConfig, filter_repr
from slamviz.core.models import Models
from slamviz.core.models.course import course_models
from slamviz.core.numerics import Matrix, Vector, every_landmark_block
from slamviz.core.records import Measurement, Motion
from slamviz.core.steps import InitStep, PoseBelief, PredictStep, StateSnapshot, UpdateStep, frozen


@dataclass(frozen=True)
class GlobalUpdate:
    """One global update: why, its cost, and A's and B's sizes (landmarks) after it."""

    reason: str
    seconds: float
    a_landmarks: int
    b_landmarks: int


class CompressedEkf:
    """EKF-SLAM whose updates touch only the region around the robot (module docstring); it
    follows the ``Filter`` protocol and gives the full EKF's x and P."""

    def __init__(
        self, config: FilterConfig = FilterConfig(), models: Models | None = None, jacobians: Jacobians | None = None
    ) -> None:
        self.config = config
        self.models = models or course_models(config.sigmas)
        self.region = config.region
        self.jacobians = jacobians or jacobians_for(config.jacobians, config.initial_pose)  # shared by every A
        self.local = EkfSlam(config, self.models, jacobians=self.jacobians)
        self.b_ids: list[int] = []
        self.x_B = np.zeros(0)
        self.P_BB = np.zeros((0, 0))  # lower triangle current: B's covariance at the phase's start
        self._b_variances: Vector | None = None  # P_BB's diagonal (``variances``), None once P_BB changes
        self.P_AB0 = np.zeros((3, 0))
        self.centre = np.array(config.initial_pose[:2], dtype=np.float64)
        self.updates: list[GlobalUpdate] = []  # every global update so far
        self._entered: list[int] = []  # every slot's landmark (anchors too), in the order it entered
        self._added: list[int] = []  # the landmarks (points) among them, in that order
        self._slots: dict[int, int] = {}  # slot() of each, remade when landmarks come or go
        self._orders: tuple[np.ndarray, np.ndarray] | None = None  # see _indices
        self._b_changed = True  # B changed since the run loop last checked the state
        self._start_phase()

    def __repr__(self) -> str:
        region = f"region=(A {len(self.local.landmark_ids)}, B {len(self.b_ids)})"
        return filter_repr(self, region, f"global_updates={len(self.updates)}")

    # -- the phase's bookkeeping ---------------------------------------------------------
    def _start_phase(self) -> None:
        n = len(self.local.stored_x)
        self.Phi, self.theta = np.eye(n), np.zeros(n)
        self._Psi_rows: list[Matrix] = []  # Psi = R^T R with R these rows stacked (see _Psi_factor)
        self._pending = False  # whether Phi, Psi, theta hold anything B has not been given

    def _Psi_factor(self) -> Matrix:
        """R with R^T R = Psi = sum M~^T M~ over the phase's corrections (M~ = L^-1 H_A Phi): the
        stacked M~, triangularised (QR) when they outnumber Psi's columns. The global update uses
        the factor, as the full EKF uses each W; Psi itself is never formed."""
        n = len(self.theta)
        if not self._Psi_rows:
            return np.zeros((0, n))
        R = np.vstack(self._Psi_rows)
        if len(R) > n:
            R = np.linalg.qr(R, mode="r")
            self._Psi_rows = [R]
        return R

    def global_update(self, reason: str = "read") -> None:
        """Apply Phi, Psi and theta to B (module docstring) and start a new phase over the same
        partition; a no-op when nothing is pending."""
        if self._pending:
            start = time.perf_counter()
            self._apply()
            self._record(reason, start)

    def _apply(self) -> None:
        """P_BB -= P_AB0^T Psi P_AB0 = (R P_AB0)^T (R P_AB0) with Psi = R^T R (``_Psi_factor``: a
        symmetric downdate of rank at most n_A, in place), x_B += P_AB0^T theta, P_AB = Phi P_AB0;
        then a new phase."""
        if self._pending and self.b_ids:
            R = self._Psi_factor()
            if len(R):
                downdate_lower(self.P_BB, np.ascontiguousarray(R @ self.P_AB0))
                self._b_variances = None
            self.x_B = self.x_B + self.P_AB0.T @ self.theta
        if self._pending:
            self.P_AB0 = self.Phi @ self.P_AB0  # (n_A, n_B): A may have grown
            self._start_phase()

    def _record(self, reason: str, start: float) -> None:
        self._b_changed = True
        self.updates.append(GlobalUpdate(reason, time.perf_counter() - start, len(self.local.landmark_ids), len(self.b_ids)))

    def _repartition(self, reason: str, into_a: set[int] = frozenset()) -> None:
        """A global update, then A made the landmarks within the region's radius of the robot (and
        ``into_a``, wherever they are), B the rest, the region centred on the robot. The new blocks are gathered from
        the old ones (P_AA, P_AB, P_BB's lower triangle): one pass over P_BB, no whole P formed."""
        start = time.perf_counter()
        self._apply()
        x_A, x_B, a_ids = self.local.stored_x, self.x_B, self.local.stored_ids
        pose = x_A[:3]
        wanted = np.array(sorted(into_a | set(self.local.anchored)), dtype=np.int64)  # anchors stay in A
        near_a = np.hypot(*(x_A[3:].reshape(-1, 2) - pose[:2]).T) <= self.region.radius
        near_a |= np.isin(np.array(a_ids, dtype=np.int64), wanted)
        near_b = np.hypot(*(x_B.reshape(-1, 2) - pose[:2]).T) <= self.region.radius
        near_b |= np.isin(np.array(self.b_ids, dtype=np.int64), wanted)
        keep, out = entries(np.flatnonzero(near_a), 3), entries(np.flatnonzero(~near_a), 3)
        keep = np.concatenate([np.arange(3), keep])
        come, stay = entries(np.flatnonzero(near_b)), entries(np.flatnonzero(~near_b))
        P_AA, P_AB, P_BB = self.local._P, self.P_AB0, self.P_BB  # P_AA, P_BB: their lower triangles
        new_a = np.block([[symmetric_take(P_AA, keep, keep), P_AB[np.ix_(keep, come)]],
                          [P_AB[np.ix_(keep, come)].T, symmetric_take(P_BB, come, come)]])
        new_ab = np.block([[P_AB[np.ix_(keep, stay)], symmetric_take(P_AA, keep, out)],
                           [symmetric_take(P_BB, come, stay), P_AB[np.ix_(out, come)].T]])
        s, n_b = len(stay), len(stay) + len(out)
        new_b = np.empty((n_b, n_b))  # only its lower triangle is kept current
        gather_into(new_b[:s, :s], P_BB, stay)
        new_b[s:, :s] = P_AB[np.ix_(out, stay)]
        gather_into(new_b[s:, s:], P_AA, out)
        b_ids = self.b_ids
        moved_in = [b_ids[i] for i in np.flatnonzero(near_b)]
        self.b_ids = [b_ids[i] for i in np.flatnonzero(~near_b)] + [a_ids[i] for i in np.flatnonzero(~near_a)]
        local_ids = tuple(a_ids[i] for i in np.flatnonzero(near_a)) + tuple(moved_in)
        x_local = np.concatenate([x_A[keep], x_B[come]])
        self.local = EkfSlam.holding(
            StateSnapshot(x_local, new_a, local_ids), self.config, self.models, self.local.initialiser, self.jacobians
        )
        self.x_B = np.concatenate([x_B[stay], x_A[out]])
        self.P_BB, self.P_AB0, self._b_variances = new_b, np.ascontiguousarray(new_ab), None
        self.centre = pose[:2].copy()
        self._start_phase()
        self._changed()
        self._record(reason, start)

    def forget(self, landmarks: tuple[int, ...] | list[int]) -> None:
        """Remove ``landmarks`` from the state: their exact marginal. B's go from x_B, P_BB and
        P_AB0's columns with no global update; A's (rare: A is what the robot sees) after one,
        from the local state and P_AB's rows."""
        gone = set(landmarks)
        self.jacobians.forgot(list(gone))
        self._entered = [j for j in self._entered if j not in gone]
        self._changed()
        a_ids = self.local.stored_ids
        if in_a := [j for j in a_ids if j in gone]:
            self.global_update("forgetting landmarks of A")
            rows = [i for i in range(len(self.local.stored_x)) if i < 3 or a_ids[(i - 3) // 2] not in gone]
            self.local.forget(in_a)
            self.P_AB0 = self.P_AB0[rows]
            self._start_phase()
        self._b_changed = True
        if any(j in gone for j in self.b_ids):
            kept = [i for i, j in enumerate(self.b_ids) if j not in gone]
            cols = (2 * np.array(kept, dtype=int)[:, None] + np.arange(2)).ravel()
            self.b_ids = [self.b_ids[i] for i in kept]
            self.x_B = self.x_B[cols]
            self.P_BB = self.P_BB[np.ix_(cols, cols)]  # kept in order: the lower triangle stays lower
            self._b_variances = None
            self.P_AB0 = self.P_AB0[:, cols]

    @property
    def initialiser(self):
        """A's: what places the landmarks first seen (``Places``)."""
        return self.local.initialiser

    def checked_scope(self):
        """What the run loop's checks need to read after an operation: A alone (an ``EkfSlam``)
        when B has not changed since the last check (O(n_A) instead of O(n)), else the whole."""
        scope = self if self._b_changed else self.local
        self._b_changed = False
        return scope

    def settle(self) -> None:
        """The global update at the end of a run: every view exact."""
        self.global_update("end of the run")

    # -- the state, whole, in the order landmarks were first added (as the full EKF has it) --
    def _internal_x(self) -> Vector:
        """[x_A; x_B0 + P_AB0^T theta]: A's landmarks, then B's; exact, O(n_A n_B)."""
        x_B = self.x_B + self.P_AB0.T @ self.theta if self._pending and self.b_ids else self.x_B
        return np.concatenate([self.local.x, x_B])

    def _parts(self) -> Partitioned:
        """The whole P as its parts, with nothing pending (A's anchors left out)."""
        return Partitioned(self.local.P, self.P_AB0[self.local.shown()], self.P_BB)

    def _changed(self) -> None:
        """Landmarks came, went, moved between A and B or became points: the orders are made again when read."""
        anchored = self.local.anchored
        self._added = [j for j in self._entered if j not in anchored]
        self._orders = None
        self._slots = {}

    def _order(self) -> np.ndarray:
        """For each landmark in first-added order, its place among A's then B's landmarks."""
        return self._indices()[0]

    def _state_index(self) -> np.ndarray:
        """The internal state index of each entry of the public state."""
        return self._indices()[1]

    def _indices(self) -> tuple[np.ndarray, np.ndarray]:
        if self._orders is None:
            place = {j: i for i, j in enumerate(self.local.landmark_ids + tuple(self.b_ids))}
            order = np.array([place[j] for j in self._added], dtype=int)
            self._orders = order, np.concatenate([np.arange(3), entries(order, 3)]).astype(int)
        return self._orders

    @property
    def x(self) -> Vector:
        """The state, exact: x_A and x_B0 + P_AB0^T theta."""
        return read_only_view(self._internal_x()[self._state_index()])

    @property
    def P(self) -> Matrix:
        """The whole covariance, after a global update (exact; O(n_A n_B^2) when one is pending)."""
        full = self.covariance_as(np.float64)
        full.flags.writeable = False
        return full

    def covariance_as(self, dtype: type) -> Matrix:
        """P gathered straight into ``dtype`` (``StoresLower``: a heatmap's float32 in one pass,
        not 800 MB of float64 for 5000 landmarks and then its copy)."""
        self.global_update("read")
        return self._parts().gathered(self._state_index(), dtype)

    @property
    def landmark_ids(self) -> tuple[int, ...]:
        """In the order they were first added, as the full EKF keeps them."""
        return tuple(self._added)

    def slot(self, landmark: int) -> int:
        if not self._slots:
            self._slots = {j: 3 + 2 * i for i, j in enumerate(self._added)}
        return self._slots[landmark]

    def variances(self) -> Vector:
        """The diagonal of P: A's exact, B's as of the last global update (kept from one change of
        P_BB to the next: its diagonal is one cache miss an entry, 0.2 ms a read at 5000 landmarks)."""
        if self._b_variances is None:
            self._b_variances = np.diagonal(self.P_BB).copy()
        return read_only_view(np.concatenate([self.local.variances(), self._b_variances])[self._state_index()])

    def landmark_means(self) -> Matrix:
        return self.x[3:].reshape(-1, 2)

    def landmark_covariances(self) -> Matrix:
        """Each landmark's 2x2 block: A's exact, B's as of the last global update."""
        b = every_landmark_block(self.P_BB, first=0)
        return np.concatenate([self.local.landmark_covariances(), b])[self._order()]

    def pose_belief(self) -> PoseBelief:
        return self.local.pose_belief()

    def anchors(self) -> dict[int, tuple[Vector, Vector]]:
        """A's (an anchor stays in A until it is a point: ``HoldsAnchors``)."""
        return self.local.anchors()

    def snapshot(self) -> StateSnapshot:
        return StateSnapshot(frozen(self.x), self.P, self.landmark_ids)

    @property
    def a_ids(self) -> tuple[int, ...]:
        """The landmarks of the region (A)."""
        return self.local.landmark_ids

    def a_means(self) -> Matrix:
        """The means of A's landmarks, in ``a_ids``' order."""
        return self.local.landmark_means()

    # -- the three operations --------------------------------------------------------------
    def initialise(self, measurement: Measurement) -> InitStep:
        """The first measurement's landmarks; those beyond the region's radius go to B at once."""
        step = self.local.initialise(measurement)
        self._entered += self.local.stored_ids
        self._changed()
        self.P_AB0 = np.zeros((len(self.local.stored_x), 0))
        self._start_phase()
        far = np.hypot(*(self.local.landmark_means() - self.local.x[:2]).T) > self.region.radius
        if far.any():
            self._repartition("the first measurement reaches beyond the region")
        return step

    def predict(self, control: Motion) -> PredictStep:
        """The local predict; Phi's pose rows times its G (the one ``jacobians`` chose); a global
        update and a new region when the robot has left the region."""
        step = self.local.predict(control)
        self.Phi[:3] = self.local.G @ self.Phi[:3]
        self._pending = True
        if np.hypot(*(self.local.x[:2] - self.centre)) > self.region.leave:
            self._repartition("left the region")
        return step

    def update(self, measurement: Measurement, on_correction: Correction | None = None) -> UpdateStep:
        """The local update, each correction's linearisation accumulated into Phi, Psi, theta; a B
        landmark observed brings a global update and a new region first."""
        ids = set(measurement.landmark_ids or ())
        if ids & set(self.b_ids):  # all it observes into A: one of A beyond the radius would be placed again
            self._repartition("a landmark of B was observed", ids)

        def accumulate(correction: Linearisation) -> None:
            self._accumulate(correction)
            if on_correction is not None:
                on_correction(correction)

        held = len(self.local.stored_ids)
        step = self.local.update(measurement, accumulate)
        if self.local.resolved or self.local.appended:
            self._follow_placements()
            self._entered += self.local.stored_ids[held:]
            self._changed()
        return step

    # -- the accumulation ----------------------------------------------------------------
    def _accumulate(self, correction: Linearisation) -> None:
        """One correction of A, from the engine's own linearisation (its H, L = chol(S) and
        W^T = L^-1 H P): with M~ = L^-1 H_A Phi and w = L^-1 nu, Psi += M~^T M~ (M~ kept as
        Psi's factor's rows), theta += M~^T w, Phi -= W M~ (= W_A M)."""
        M = solve_lower(correction.L, correction.H_times(self.Phi))
        self._Psi_rows.append(M)
        self.theta += M.T @ correction.white
        self.Phi -= correction.W_t.T @ M
        self._pending = True

    def _follow_placements(self) -> None:
        """Phi after the local update's placements (module docstring): each anchor made a point,
        its rows F_p Phi[pose] + F_a its rows; then each slot appended, rows L_pose Phi[pose],
        L_pose at the pose it was placed from (the corrected one)."""
        Phi = self.Phi
        for start, F_pose, F_a in self.local.resolved:
            Phi[start : start + 2] = F_pose @ Phi[:3] + F_a @ Phi[start : start + 2]
        self.Phi = np.vstack([Phi, *(L_pose @ Phi[:3] for L_pose in self.local.appended)])
        self._pending = True
