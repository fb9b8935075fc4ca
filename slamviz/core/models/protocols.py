"""What the filter asks of a model: the motion and measurement protocols, and a model family.

A dataset's records decide its models (``slamviz.core.models.models_for``), never a flag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from slamviz.core.models.sigmas import Sigmas
from slamviz.core.numerics import Matrix, Point2D, Pose, Vector
from slamviz.core.records import Measurement, Motion, Record
from slamviz.core.steps import Placement, PoseBelief


class MotionModel(Protocol):
    def move(self, pose: Pose, control: Motion) -> tuple[Pose, Matrix, Matrix]:
        """(p', G, R_world): the moved pose (heading unwrapped), d p' / d p and the world-frame noise."""
        ...


class MeasurementModel(Protocol):
    """A sensor of d = ``len(components)`` numbers per observed landmark; the landmark is a
    2D point."""

    #: (name, is an angle) of each entry of z, e.g. (("bearing", True), ("range", False)).
    components: tuple[tuple[str, bool], ...]
    #: The frame z is expressed in when it is not the world's ("robot frame"), else "".
    frame: str

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        """(z_hat, H_p, H_l) for landmarks (m, 2): (m, d), (m, d, 3), (m, d, 2)."""
        ...

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        """nu = z - z_hat, (m, d), with any angle wrapped."""
        ...

    def noise(self, measurement: Measurement) -> Matrix:
        """Each observation's sensor noise Q_i in S, (m, d, d)."""
        ...

    def initialiser(self) -> Initialiser:
        """A new ``Initialiser`` for a run: what places landmarks seen for the first time."""
        ...


@runtime_checkable
class Invertible(Protocol):
    """A measurement model one observation of which fixes its landmark (range and bearing, a
    robot-frame point): the landmark is placed at once, and sinks can draw where z points."""

    def initialise(self, pose: Pose, z: Vector) -> tuple[Point2D, Matrix, Matrix]:
        """(l, L_p, L_z): the landmark seen at z, d l / d pose (2x3) and d l / d z (2 x d)."""
        ...


@runtime_checkable
class Locating(Protocol):
    """A measurement model whose one observation puts its landmark on a curve (a range's circle,
    a bearing's ray), drawn by sinks."""

    #: What a locus is, in words: "range rings around the robot".
    sighting: str

    def locus(self, pose: Pose, z: Vector) -> Matrix:
        """Points (n, 2) along where the landmark observed at z from ``pose`` may be."""
        ...


class Initialiser(Protocol):
    """Where landmarks seen for the first time enter the state: at once, or once enough
    observations have been gathered (delayed initialisation, ALGORITHMS.md)."""

    def place(self, pose: PoseBelief, ids: tuple[int, ...], z: Matrix, Q: Matrix) -> tuple[Placement, ...]:
        """The placements of the landmarks ``ids`` (not in the state), observed at z (m, d) with
        noise Q (m, d, d) from ``pose``, that can enter the state now; the others are kept."""
        ...

    def waiting(self) -> dict[int, int]:
        """The landmarks observed but not yet placed, with their observation counts."""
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

    @property
    def sighting(self) -> str:
        """What ``sightings`` draws, in words (a legend's)."""
        if isinstance(self.measurement, Locating):
            return self.measurement.sighting
        return "rays to the measured points"

    def sightings(self, pose: Pose, measurement: Measurement) -> list[Matrix] | np.ndarray:
        """What each observation of ``measurement`` says from ``pose``, as a polyline (n, 2): the ray
        to the point it fixes (an ``Invertible`` model: all of them one array (m, 2, 2), which Rerun
        converts at once), else the model's ``locus``."""
        if isinstance(self.measurement, Locating):
            return [self.measurement.locus(pose, z) for z in measurement.z]
        points = self.points(pose, measurement)
        return np.stack([np.broadcast_to(pose[:2], points.shape), points], axis=1)

    def points(self, pose: Pose, measurement: Measurement) -> Matrix:
        """Where each observation of ``measurement`` puts its landmark, seen from ``pose``, (m, 2);
        (0, 2) for a model whose one observation does not fix a landmark."""
        if not isinstance(self.measurement, Invertible):
            return np.zeros((0, 2))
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
