"""What the filter asks of a model: the motion and measurement protocols, and a model family.

A dataset's records decide its models (``slamviz.core.models.models_for``), never a flag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from slamviz.core.numerics import Matrix, Point2D, Pose
from slamviz.core.records import Measurement, Motion, Record

if TYPE_CHECKING:
    from slamviz.core.models.course import Sigmas


class MotionModel(Protocol):
    def move(self, pose: Pose, control: Motion) -> tuple[Pose, Matrix, Matrix]:
        """(p', G, R_world): the moved pose (heading unwrapped), d p' / d p and the world-frame noise."""
        ...


class MeasurementModel(Protocol):
    #: (name, is an angle) of each entry of z, e.g. (("bearing", True), ("range", False)).
    components: tuple[tuple[str, bool], ...]
    #: The frame z is expressed in when it is not the world's ("robot frame"), else "".
    frame: str

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        """(z_hat, H_p, H_l) for landmarks (m, 2): (m, 2), (m, 2, 3), (m, 2, 2)."""
        ...

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        """nu = z - z_hat, (m, 2), with any angle wrapped."""
        ...

    def initialise(self, pose: Pose, z: Point2D) -> tuple[Point2D, Matrix, Matrix]:
        """(l, L_p, L_z): the landmark seen at z, d l / d pose (2x3) and d l / d z (2x2)."""
        ...

    def noise(self, measurement: Measurement) -> Matrix:
        """Each observation's sensor noise, (m, 2, 2)."""
        ...


@dataclass(frozen=True)
class Models:
    motion: MotionModel
    measurement: MeasurementModel

    def dead_reckoning(self, start: Pose, records: tuple[Record, ...]) -> Matrix:
        """Poses (n + 1, 3) from applying the n controls among ``records`` alone, no corrections."""
        poses = [np.asarray(start, dtype=np.float64)]
        for record in records:
            if not isinstance(record, Measurement):
                poses.append(self.motion.move(poses[-1], record)[0])
        return np.array(poses)

    def points(self, pose: Pose, measurement: Measurement) -> Matrix:
        """Where each observation of ``measurement`` puts its landmark, seen from ``pose``, (m, 2)."""
        return np.reshape([self.measurement.initialise(pose, z)[0] for z in measurement.z], (-1, 2))


@dataclass(frozen=True)
class Family:
    """A pair of models and what data written in them implies: ``make(sigmas)`` builds the
    models (the course model's ``Sigmas`` give R and Q); ``noise_from_records``: the records
    carry their own noise, so the sigmas do not apply; ``pose_sigmas``: the initial pose's
    default sigmas."""

    name: str
    make: Callable[[Sigmas], Models]
    noise_from_records: bool
    pose_sigmas: tuple[float, float, float]
