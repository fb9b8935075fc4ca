"""The initialiser of models one observation inverts: every new landmark placed at once."""

from __future__ import annotations

from slamviz.core.models.protocols import Invertible
from slamviz.core.numerics import Matrix
from slamviz.core.steps import Placement, PoseBelief


class Inverting:
    """l = g(p, z), L_p = d g / d p, noise L_z Q L_z^T with L_z = d g / d z (docs/model.md "Landmark
    initialisation"), ``g`` the model's ``initialise``."""

    def __init__(self, model: Invertible) -> None:
        self.model = model

    def place(self, pose: PoseBelief, ids: tuple[int, ...], z: Matrix, Q: Matrix) -> tuple[Placement, ...]:
        placements = []
        for j, z_j, Q_j in zip(ids, z, Q):
            mean, L_pose, L_z = self.model.initialise(pose.mean, z_j)
            placements.append(Placement(j, mean, L_pose, L_z @ Q_j @ L_z.T))
        return tuple(placements)

    def waiting(self) -> dict[int, int]:
        """Nothing waits: every landmark is placed when first seen."""
        return {}
