"""Immutable step results: what one filter operation did, for sinks to render.

A step result holds small things (pose beliefs, innovations); sinks that need the whole state
read the engine's read-only ``x`` and ``P`` while handling the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from slamviz.core.association.decisions import Association
from slamviz.core.numerics import Matrix, Point2D, Pose, Vector, landmark_blocks
from slamviz.core.records import Measurement, Motion
from slamviz.core.reprs import ids_text, numbers_text


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy of ``a``, so a step result cannot change after it is made."""
    out = np.array(a, dtype=np.float64, copy=True)
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class PoseBelief:
    """The pose mean (3,) and its covariance (3, 3)."""

    mean: Pose
    cov: Matrix

    def __repr__(self) -> str:
        return f"PoseBelief(mean={numbers_text(self.mean)}, sd={numbers_text(np.sqrt(np.diagonal(self.cov)))})"


@dataclass(frozen=True, eq=False)
class Placement:
    """A landmark entering the state (docs/model.md "Landmark initialisation"), from the current pose
    p: mean l, P_ll = L_p P_pp L_p^T + ``noise`` and cross-covariances L_p P[pose, :]."""

    landmark: int
    mean: Point2D
    L_pose: Matrix  # (2, 3)
    noise: Matrix  # (2, 2): what the sensor adds beyond the pose's uncertainty


@dataclass(frozen=True, eq=False)
class Innovation:
    """One landmark's correction: z, z_hat, nu = z - z_hat (bearing wrapped), S and NIS = nu^T S^-1 nu,
    with the pose and this landmark's 2x2 covariance right after the correction it was part of,
    and that covariance just before it (in sequential mode, after the line's earlier corrections).

    ``S`` is this landmark's own 2x2 innovation covariance (a block of the stacked S in batch mode).
    """

    landmark: int
    z: Point2D
    z_hat: Point2D
    nu: Point2D
    S: Matrix
    nis: float
    posterior: PoseBelief
    landmark_cov: Matrix
    landmark_cov_prior: Matrix


@dataclass(frozen=True, eq=False)
class InitStep:
    """Landmarks initialised from a measurement (docs/model.md "Landmark initialisation")."""

    record: Measurement
    landmarks: tuple[int, ...]
    pose: PoseBelief
    kind: str = field(default="init", init=False)
    association: Association | None = None  # when the filter associated the returns itself

    @property
    def posterior(self) -> PoseBelief:
        """The pose after this step, as every step has it (initialisation leaves it as it was)."""
        return self.pose

    def __repr__(self) -> str:
        return f"InitStep(record={self.record!r}, landmarks={ids_text(self.landmarks)}, pose={numbers_text(self.pose.mean)})"


@dataclass(frozen=True, eq=False)
class PredictStep:
    """The pose before and after applying a control (docs/model.md "Motion")."""

    record: Motion
    prior: PoseBelief
    posterior: PoseBelief
    kind: str = field(default="predict", init=False)
    association: None = field(default=None, init=False)  # a control has nothing to associate

    def __repr__(self) -> str:
        return f"PredictStep(record={self.record!r}, pose={moved(self.prior, self.posterior)})"


@dataclass(frozen=True, eq=False)
class UpdateStep:
    """The pose before and after a measurement line, with each known landmark's innovation and
    the landmarks it saw for the first time (``initialised``, added after the correction).

    ``nis`` is the NIS of the line's m known landmarks with ``dof`` = 2m degrees of freedom: the
    stacked nu^T S^-1 nu in batch mode, the sum of the per-landmark NIS in sequential mode.
    A filter that associates returns itself gives ``record`` with the ids it chose (the returns
    it discarded left out) and says what it decided in ``association``.
    """

    record: Measurement
    prior: PoseBelief
    posterior: PoseBelief
    innovations: tuple[Innovation, ...]
    nis: float
    dof: int
    placements: tuple[Placement, ...] = ()  # the landmarks added after the correction
    kind: str = field(default="update", init=False)
    association: Association | None = None  # when the filter associated the returns itself
    forgotten: tuple[int, ...] = ()  # landmarks removed from the state after it (marginalised)

    @property
    def initialised(self) -> tuple[int, ...]:
        """The landmarks added after the correction."""
        return tuple(p.landmark for p in self.placements)

    def __repr__(self) -> str:
        forgotten = f", forgotten={ids_text(self.forgotten)}" if self.forgotten else ""
        return (f"UpdateStep(record={self.record!r}, corrected={len(self.innovations)}, nis={self.nis:.4g}, "
                f"dof={self.dof}, initialised={ids_text(self.initialised)}{forgotten}, "
                f"pose={moved(self.prior, self.posterior)})")


def moved(prior: PoseBelief, posterior: PoseBelief) -> str:
    """``(x, y, theta) -> (x', y', theta')``: what a step did to the pose mean."""
    return f"{numbers_text(prior.mean)} -> {numbers_text(posterior.mean)}"


Step = InitStep | PredictStep | UpdateStep


class State(Protocol):
    """Read-only views of a filter's state after a step: what sinks read (the filter itself, or a
    ``StateSnapshot`` of it)."""

    @property
    def x(self) -> Vector:
        """The state (3 + 2k,): pose (m, m, rad), then each landmark's (x, y) in metres."""
        ...

    @property
    def P(self) -> Matrix:
        """The covariance (3 + 2k, 3 + 2k), exactly symmetric."""
        ...

    @property
    def landmark_ids(self) -> tuple[int, ...]:
        """Landmark ids in state order."""
        ...

    def slot(self, landmark: int) -> int:
        """Index in x of landmark ``landmark``'s x coordinate (its y follows)."""
        ...

    def variances(self) -> Vector:
        """The diagonal of P, (3 + 2k,)."""
        ...

    def landmark_means(self) -> Matrix:
        """Landmark positions (k, 2) in state order."""
        ...

    def landmark_covariances(self) -> Matrix:
        """Each landmark's 2x2 position covariance block, (k, 2, 2), in state order."""
        ...


def state_size(state: State) -> int:
    """The entries of ``state.x``, 3 + 2k (docs/model.md "State"), without reading x: the compressed
    form builds x afresh at every read (x_B0 + P_AB0^T theta, O(n_A n_B))."""
    return 3 + 2 * len(state.landmark_ids)


@dataclass(frozen=True, eq=False)
class StateSnapshot:
    """A copy of a filter's x and P after a step, read like the engine's own state views; for a
    filter that associates returns itself, which true landmark each landmark was started from
    (``origins``, see ``Associating``)."""

    x: Vector
    P: Matrix
    landmark_ids: tuple[int, ...]
    origins: dict[int, int | None] | None = None

    def __repr__(self) -> str:
        return f"StateSnapshot(landmarks={len(self.landmark_ids)}, state={len(self.x)}, pose={numbers_text(self.x[:3])})"

    def slot(self, landmark: int) -> int:
        return 3 + 2 * self.landmark_ids.index(landmark)

    def variances(self) -> Vector:
        return np.diagonal(self.P)

    def landmark_means(self) -> Matrix:
        return self.x[3:].reshape(-1, 2)

    def landmark_covariances(self) -> Matrix:
        return landmark_blocks(self.P, 3 + 2 * np.arange(len(self.landmark_ids)))


def state_names(landmark_ids: tuple[int, ...]) -> list[str]:
    """'x', 'y', 'theta', then 'L3.x', 'L3.y', ... in state order."""
    return ["x", "y", "theta"] + [f"L{j}.{axis}" for j in landmark_ids for axis in ("x", "y")]
