"""The Victoria Park model: relative-pose odometry and robot-frame point observations.

The model of iSAM-format data such as Victoria Park (docs/datasets.md, "Victoria Park"):
a control is a relative pose delta = (dx, dy, dtheta) in the robot frame, composed with the pose
(p' = p (+) delta); a landmark is observed at z = (zx, zy) = Rot(theta)^T (l - t) in the robot
frame, t = (x, y). Plain functions of plain arrays, tested against finite differences; then the
two model objects the filter calls, each record bringing its own noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.models.course import motion_noise_world
from slamviz.core.models.inverting import Inverting
from slamviz.core.models.protocols import Family, Models
from slamviz.core.numerics import Matrix, Point2D, Pose, Vector
from slamviz.core.records import Measurement, Odometry


def compose(pose: Pose, delta: Vector) -> Pose:
    """p (+) delta = (x + c dx - s dy, y + s dx + c dy, theta + dtheta), c, s of theta.

    The heading is left unwrapped here and wrapped by the caller that stores it."""
    x, y, theta = pose
    dx, dy, dtheta = delta
    c, s = np.cos(theta), np.sin(theta)
    return np.array([x + c * dx - s * dy, y + s * dx + c * dy, theta + dtheta])


def compose_jacobian(pose: Pose, delta: Vector) -> Matrix:
    """G = d (p (+) delta) / d p = [[1, 0, -s dx - c dy], [0, 1, c dx - s dy], [0, 0, 1]].

    (The Jacobian with respect to delta is Rot(theta), so the delta's covariance enters the
    world frame as Rot(theta) Sigma Rot(theta)^T: ``course.motion_noise_world``.)"""
    theta = pose[2]
    dx, dy = delta[0], delta[1]
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])


def measure_point(pose: Pose, landmark: Point2D) -> Point2D:
    """z_hat = Rot(theta)^T (l - t): the landmark in the robot frame; (2,) or (m, 2) for (m, 2)."""
    landmark = np.asarray(landmark, dtype=np.float64)
    dx, dy = landmark[..., 0] - pose[0], landmark[..., 1] - pose[1]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def point_jacobians(pose: Pose, landmark: Point2D) -> tuple[Matrix, Matrix]:
    """(H_p, H_l) of ``measure_point``: H_p = [-Rot^T | (zy, -zx)^T] (2x3), H_l = Rot^T (2x2);
    stacks (m, 2, 3) and (m, 2, 2) for landmarks (m, 2)."""
    z = measure_point(pose, landmark)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    R_t = np.array([[c, s], [-s, c]])
    H_landmark = np.broadcast_to(R_t, z.shape[:-1] + (2, 2)).copy()
    d_theta = np.stack([z[..., 1], -z[..., 0]], axis=-1)[..., None]
    H_pose = np.concatenate([-H_landmark, d_theta], axis=-1)
    return H_pose, H_landmark


def inverse_point(pose: Pose, z: Point2D) -> Point2D:
    """l = t + Rot(theta) z: the world position of a point seen at z in the robot frame."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.array([pose[0] + c * z[0] - s * z[1], pose[1] + s * z[0] + c * z[1]])


def inverse_point_jacobians(pose: Pose, z: Point2D) -> tuple[Matrix, Matrix]:
    """(L_p, L_z) of ``inverse_point``: L_p = [I | (-s zx - c zy, c zx - s zy)^T], L_z = Rot(theta)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    L_pose = np.array([[1.0, 0.0, -s * z[0] - c * z[1]], [0.0, 1.0, c * z[0] - s * z[1]]])
    return L_pose, np.array([[c, -s], [s, c]])


class RelativePose:
    """u = delta (dx, dy, dtheta) composed with the pose, noise ``Odometry.cov`` (robot frame)."""

    def move(self, pose: Pose, control: Odometry) -> tuple[Pose, Matrix, Matrix]:
        return (
            compose(pose, control.delta),
            compose_jacobian(pose, control.delta),
            motion_noise_world(pose[2], control.cov),
        )


@dataclass(frozen=True)
class RobotFramePoint:
    """z = Rot(theta)^T (l - t), noise ``Measurement.cov``; a difference of points, nothing wrapped."""

    components = (("x", False), ("y", False))  # (name, is an angle) of z's entries
    frame = "robot frame"

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        return (measure_point(pose, landmarks), *point_jacobians(pose, landmarks))

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        return np.asarray(z, dtype=np.float64) - z_hat

    def initialise(self, pose: Pose, z: Vector) -> tuple[Point2D, Matrix, Matrix]:
        return (inverse_point(pose, z), *inverse_point_jacobians(pose, z))

    def noise(self, measurement: Measurement) -> Matrix:
        if measurement.cov is None:
            raise ValueError(f"line {measurement.line}: robot-frame points need their covariance")
        return measurement.cov

    def initialiser(self) -> Inverting:
        return Inverting(self)


#: The first pose of such data is the map's origin, known to about a millimetre and a milliradian.
ORIGIN_SIGMAS = (1e-3, 1e-3, 1e-3)

def relative_pose_models(sigmas: object) -> Models:
    """Relative-pose odometry and robot-frame points; the noise is each record's, so the course
    model's ``sigmas`` are not used."""
    return Models(RelativePose(), RobotFramePoint())


#: iSAM files (Victoria Park): the noise is each record's; the filter's sigmas do not apply.
RELATIVE_POSE = Family("relative-pose", relative_pose_models, noise_from_records=True, pose_sigmas=ORIGIN_SIGMAS)
