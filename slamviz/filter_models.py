"""The motion and measurement models a dataset runs the filter with, as objects the engine calls.

A dataset's records decide its models (``models_for``), never a flag: the course format and the
slamviz log are drive-then-turn controls with range-bearing measurements (MODEL.md), noise from
the filter's sigmas; iSAM files (Victoria Park) are relative-pose odometry with robot-frame
points (``slamviz.odometry``), noise from each record.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from slamviz import models, odometry
from slamviz.dataset.records import Control, Dataset, Measurement, Motion, Odometry, Record
from slamviz.models import Matrix, Point2D, Pose, Vector

if TYPE_CHECKING:
    from slamviz.engine import Sigmas


class MotionModel(Protocol):
    def move(self, pose: Pose, control: Motion) -> tuple[Pose, Matrix, Matrix]:
        """(p', G, R_world): the moved pose (heading unwrapped), d p' / d p and the world-frame noise."""
        ...

    def describe(self, control: Motion) -> str:
        """The control in words, for the narration and the log."""
        ...


class MeasurementModel(Protocol):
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

    def describe(self, nu: Vector) -> str:
        """One observation's innovation (2,) in words."""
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
class DriveTurn:
    """u = (d, alpha) with robot-frame noise R (MODEL.md "Motion")."""

    R: Matrix

    def move(self, pose: Pose, control: Control) -> tuple[Pose, Matrix, Matrix]:
        return (
            models.motion(pose, control.d, control.alpha),
            models.motion_jacobian(pose, control.d),
            models.motion_noise_world(pose[2], self.R),
        )

    def describe(self, control: Control) -> str:
        return f"drive {control.d:.3f} m, then turn {np.degrees(control.alpha):+.1f} deg"


@dataclass(frozen=True)
class RangeBearing:
    """z = (beta, r) with noise Q per landmark (MODEL.md "Measurement")."""

    Q: Matrix

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        return (models.measure(pose, landmarks), *models.measurement_jacobians(pose, landmarks))

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        return models.innovation(z, z_hat)

    def initialise(self, pose: Pose, z: Point2D) -> tuple[Point2D, Matrix, Matrix]:
        return (models.inverse_measure(pose, z), *models.inverse_measure_jacobians(pose, z))

    def noise(self, measurement: Measurement) -> Matrix:
        return np.broadcast_to(self.Q, (len(measurement.landmark_ids), 2, 2))

    def describe(self, nu: Vector) -> str:
        return f"bearing {np.degrees(nu[0]):+.2f} deg, range {nu[1]:+.3f} m"


class RelativePose:
    """u = delta (dx, dy, dtheta) composed with the pose, noise ``Odometry.cov`` (robot frame)."""

    def move(self, pose: Pose, control: Odometry) -> tuple[Pose, Matrix, Matrix]:
        return (
            odometry.compose(pose, control.delta),
            odometry.compose_jacobian(pose, control.delta),
            models.motion_noise_world(pose[2], control.cov),
        )

    def describe(self, control: Odometry) -> str:
        dx, dy, dtheta = control.delta
        return f"move ({dx:.3f}, {dy:.3f}) m in the robot frame and turn {np.degrees(dtheta):+.2f} deg"


class RobotFramePoint:
    """z = Rot(theta)^T (l - t), noise ``Measurement.cov``; a difference of points, nothing wrapped."""

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        return (odometry.measure_point(pose, landmarks), *odometry.point_jacobians(pose, landmarks))

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        return np.asarray(z, dtype=np.float64) - z_hat

    def initialise(self, pose: Pose, z: Vector) -> tuple[Point2D, Matrix, Matrix]:
        return (odometry.inverse_point(pose, z), *odometry.inverse_point_jacobians(pose, z))

    def noise(self, measurement: Measurement) -> Matrix:
        if measurement.cov is None:
            raise ValueError(f"line {measurement.line}: robot-frame points need their covariance")
        return measurement.cov

    def describe(self, nu: Vector) -> str:
        return f"x {nu[0]:+.3f} m, y {nu[1]:+.3f} m (robot frame)"


def course_models(sigmas: Sigmas) -> Models:
    """Drive-then-turn controls and range-bearing measurements with the filter's R and Q."""
    return Models(DriveTurn(sigmas.R), RangeBearing(sigmas.Q))


#: The formats whose records carry their own noise and use the Victoria Park model.
RELATIVE_POSE_FORMATS = ("isam",)
#: Their first pose is the map's origin, known to about a millimetre and a milliradian.
ORIGIN_SIGMAS = (1e-3, 1e-3, 1e-3)



def models_for(dataset: Dataset, sigmas: Sigmas) -> Models:
    """The models ``dataset``'s records are written in (``sigmas``: the course model's noise)."""
    if dataset.format in RELATIVE_POSE_FORMATS:
        return Models(RelativePose(), RobotFramePoint())
    return course_models(sigmas)
