"""The EKF's stored state and its read-only views for sinks (``protocol.State``).

x, P's lower triangle (``lower``: only it is kept current; ``P`` materialises the exactly
symmetric matrix for readers) and which slots belong to which landmark (``_slot``), in one place.
A model whose landmarks enter anchored (``models.anchored``) has slots that hold an anchor, not a
point: every view (``x``, ``P``, ``landmark_ids``, ``slot``, ...) leaves them out, which in
covariance form is their exact marginal; ``stored_x``, ``stored_ids`` and ``shown`` say what is
stored, for the compressed form, whose A is such a state.
"""

from __future__ import annotations

import numpy as np

from slamviz.core.filters.lower import from_lower, read_only_view, symmetric_take
from slamviz.core.filters.partition import entries
from slamviz.core.models.anchored import Anchors
from slamviz.core.numerics import Matrix, Vector, every_landmark_block
from slamviz.core.steps import PoseBelief, StateSnapshot, frozen

POSE = slice(0, 3)


class StoredState:
    """x, the lower triangle of P and the landmarks' slots (module docstring), with their views."""

    _x: Vector
    _P: Matrix
    _slot: dict[int, int]
    _anchors: Anchors | None
    _shown: tuple[np.ndarray, dict[int, int]] | None

    # -- read-only views for sinks -------------------------------------------------------
    @property
    def x(self) -> Vector:
        """The state (3 + 2k,), read-only view."""
        return read_only_view(self._x if (shown := self._view()) is None else self._x[shown[0]])

    @property
    def P(self) -> Matrix:
        """The covariance (3 + 2k, 3 + 2k), exactly symmetric, built from the stored lower
        triangle: a fresh read-only array, O(k^2) (use ``variances`` and
        ``landmark_covariances`` for the cheap parts)."""
        full = self.covariance_as(np.float64)
        full.flags.writeable = False
        return full

    def covariance_as(self, dtype: type) -> Matrix:
        """P in ``dtype``, built from the stored lower triangle: a fresh writable array (``StoresLower``)."""
        return from_lower(self._P, dtype) if (shown := self._view()) is None else symmetric_take(self._P, shown[0], shown[0]).astype(dtype)

    def variances(self) -> Vector:
        """The diagonal of P (3 + 2k,), read-only view."""
        return read_only_view(np.diagonal(self._P) if (shown := self._view()) is None else np.diagonal(self._P)[shown[0]])

    @property
    def landmark_ids(self) -> tuple[int, ...]:
        """Landmark ids in state order."""
        return tuple(self._slot if (shown := self._view()) is None else shown[1])

    def slot(self, landmark: int) -> int:
        """Index in x of landmark ``landmark``'s x coordinate (its y follows)."""
        return self._slot[landmark] if (shown := self._view()) is None else shown[1][landmark]

    @property
    def anchored(self) -> dict[int, Vector]:
        """The stored slots that hold an anchor, each with where it was first seen from (empty for
        a model whose landmarks enter as points); kept current as anchors come and become points."""
        return {} if self._anchors is None else self._anchors.origins

    def anchors(self) -> dict[int, tuple[Vector, Vector]]:
        """Each landmark held as an anchor: (where it was first seen from, its locus a) (``HoldsAnchors``)."""
        return {j: (origin, read_only_view(self._x[self._slot[j] : self._slot[j] + 2])) for j, origin in self.anchored.items()}

    def _view(self) -> tuple[np.ndarray, dict[int, int]] | None:
        """Where the views' entries are in the stored state, and each landmark's slot() among them;
        None when no slot holds an anchor (the views are the stored state)."""
        if not (anchored := self.anchored):
            return None
        if self._shown is None:
            placed = [j for j in self._slot if j not in anchored]
            at = np.array([(self._slot[j] - 3) // 2 for j in placed], dtype=int)
            self._shown = np.concatenate([np.arange(3), entries(at, 3)]), {j: 3 + 2 * i for i, j in enumerate(placed)}
        return self._shown

    def pose_belief(self) -> PoseBelief:
        return PoseBelief(frozen(self._x[POSE]), frozen(self._block(POSE)))

    def landmark_means(self) -> Matrix:
        """Landmark positions (k, 2) in state order, read-only view."""
        return self.x[3:].reshape(-1, 2)

    def landmark_covariances(self) -> Matrix:
        """Each landmark's 2x2 position covariance block, (k, 2, 2), in state order."""
        blocks = every_landmark_block(self._P)
        return blocks if (shown := self._view()) is None else blocks[(shown[0][3::2] - 3) // 2]

    def snapshot(self) -> StateSnapshot:
        """A copy of the current state that later steps do not change."""
        return StateSnapshot(frozen(self.x), self.P, self.landmark_ids)

    @property
    def stored_x(self) -> Vector:
        """The state as stored, anchors included (``x`` leaves them out), read-only view."""
        return read_only_view(self._x)

    def stored_P(self) -> Matrix:
        """P as stored, anchors included, exactly symmetric (a fresh array): what a linearisation's
        indices address and ``set_covariance`` takes."""
        return from_lower(self._P)

    @property
    def stored_ids(self) -> tuple[int, ...]:
        """The ids of the stored slots, anchors included, in state order (``holding`` takes them)."""
        return tuple(self._slot)

    def shown(self) -> np.ndarray:
        """The stored entries the views show, in their order."""
        return np.arange(len(self._x)) if (shown := self._view()) is None else shown[0]

    def pose_rows(self) -> Matrix:
        """P[pose, :] (3 x n, a copy), O(n)."""
        return self._pose_rows() if (shown := self._view()) is None else self._pose_rows()[:, shown[0]]

    def covariance_block(self, idx: np.ndarray) -> Matrix:
        """P[idx, idx] (a copy) for state indices ``idx``, from the lower triangle."""
        idx = idx if (shown := self._view()) is None else shown[0][idx]
        return symmetric_take(self._P, idx, idx)

    # -- reading the lower-triangle storage ----------------------------------------------
    def _block(self, rows: slice) -> Matrix:
        """The symmetric diagonal block P[rows, rows] (a copy), from its lower triangle."""
        return from_lower(self._P[rows, rows])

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

