"""Anchored initialisation (ALGORITHMS.md "Range-only and bearing-only landmarks"): a landmark one
observation can't fix enters the state at its first sighting, not as a point but as the
parameters a of the locus that sighting puts it on (a bearing's ray: its line), with the exact
first-order cross-covariances of any placement (docs/model.md "Landmark initialisation"):

    a = g(p, z),   P_aa = G_p P_pp G_p^T + G_z Q G_z^T,   P_a,rest = G_p P_pose,rest

An anchor is no landmark: the filter keeps it out of every view of its state and corrects with
nothing it predicts. When a later observation z' from the pose p' determines the point, the
model's l = f(a, p', z') replaces a where it stands, to first order with every cross-covariance:

    x_l = f(a, p', z'),   P <- T P T^T + F_z Q' F_z^T,   T = I but for l's rows, [F_p ... F_a ...]

so the odometry between the two sightings, shared by every landmark anchored before it, is in P
(a delayed fit, ``delayed.Delayed``, treats each landmark's as its own: the bearing-only NEES of
docs/models.md). Determined means: the model finds a point (a bearing's two rays far enough apart
for how well the angle between them is known, ahead of both), and l's largest standard deviation given the pose now,

    P_ll|p = P_ll - P_lp P_pp^-1 P_pl    (where it is from the robot: the robot's own doubt left out),

is at most ``SPREAD`` of its distance from the robot: f is linear enough there. An observation that
does not determine the point is not used.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from slamviz.core.numerics import Matrix, Pose, Vector, symmetric
from slamviz.core.steps import Placement, PoseBelief

SPREAD = 0.03  # a point once its standard deviation from the robot is at most this share of its distance


@runtime_checkable
class Anchoring(Protocol):
    """A measurement model whose landmarks enter as their first sighting's locus (``Anchors``)."""

    def anchor(self, pose: Pose, z: Vector) -> tuple[Vector, Matrix, Matrix]:
        """The locus a (2,) of an observation z from ``pose``, with G_p = da/dp (2, 3) and G_z = da/dz (2, d)."""
        ...

    def resolve(
        self, a: Vector, origin: Vector, pose: Pose, joint: Matrix, z: Vector, Q: Matrix
    ) -> tuple[Vector, Matrix, Matrix, Matrix] | None:
        """The point l (2,) where locus a, first seen from the position ``origin``, meets the
        observation z (noise Q) from ``pose`` (``joint``: the covariance (5, 5) of pose and a),
        with F_a (2, 2), F_p (2, 3) and F_z (2, d); None when the two do not fix a point, or not
        well enough for f to be linear over their doubt."""
        ...

    def drawn(self, a: Vector, origin: Vector) -> Matrix:
        """Points (n, 2) along locus a, first seen from the position ``origin``: what a recording
        draws while the landmark waits for the observation that places it."""
        ...


class Anchors:
    """The landmarks in the state as anchors: where each was first seen from, and its sightings."""

    def __init__(self, model: Anchoring) -> None:
        self.model = model
        self.origins: dict[int, Vector] = {}
        self._sightings: dict[int, int] = {}

    def waiting(self) -> dict[int, int]:
        return dict(self._sightings)

    def place(self, pose: PoseBelief, ids: tuple[int, ...], z: Matrix, Q: Matrix) -> tuple[Placement, ...]:
        """Every landmark ``ids`` as its anchor (module docstring): a Placement of a, G_p and G_z Q G_z^T."""
        placements = []
        for j, z_j, Q_j in zip(ids, z, Q):
            a, G_pose, G_z = self.model.anchor(pose.mean, z_j)
            self.origins[j], self._sightings[j] = np.array(pose.mean[:2], dtype=np.float64), 1
            placements.append(Placement(j, a, G_pose, G_z @ Q_j @ G_z.T))
        return tuple(placements)

    def resolve(
        self, landmark: int, a: Vector, pose: Pose, joint: Matrix, z: Vector, Q: Matrix
    ) -> tuple[Vector, Matrix, Matrix, Matrix] | None:
        """The model's point for anchor a of ``landmark`` and observation z from ``pose``, or None (counted)."""
        self._sightings[landmark] += 1
        return self.model.resolve(a, self.origins[landmark], pose, joint, z, Q)

    @staticmethod
    def determined(l: Vector, P_ll: Matrix, P_lp: Matrix, pose: PoseBelief) -> bool:
        """Whether l's largest standard deviation given ``pose`` (module docstring; P_lp its
        cross-covariance with the pose) is at most ``SPREAD`` of its distance from the robot."""
        given = symmetric(P_ll - P_lp @ np.linalg.solve(pose.cov, P_lp.T))
        return bool(np.sqrt(max(np.linalg.eigvalsh(given)[-1], 0.0)) <= SPREAD * np.hypot(*(l - pose.mean[:2])))

    def resolved(self, landmark: int) -> None:
        """``landmark`` is no anchor now: a point, or forgotten (``filters.forgetting``)."""
        del self.origins[landmark], self._sightings[landmark]
