"""The course's model (docs/model.md): drive-then-turn controls, range-bearing measurements.

Plain functions of plain arrays, named as in docs/model.md, so each can be read beside its equation
and tested against finite differences; then the two model objects the filter calls, with R and Q
from the filter's ``Sigmas``. Pose p = (x, y, theta); landmark l = (lx, ly); measurement z = (beta, r).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.models.inverting import Inverting
from slamviz.core.models.protocols import Family, Models
from slamviz.core.models.sigmas import Sigmas
from slamviz.core.numerics import Matrix, Point2D, Pose, Vector, wrap
from slamviz.core.records import Control, Measurement


def motion(pose: Pose, d: float, alpha: float) -> Pose:
    """x' = x + d cos(theta), y' = y + d sin(theta), theta' = theta + alpha (docs/model.md "Motion").

    The heading is left unwrapped here and wrapped by the caller that stores it.
    """
    x, y, theta = pose
    return np.array([x + d * np.cos(theta), y + d * np.sin(theta), theta + alpha])


def motion_jacobian(pose: Pose, d: float) -> Matrix:
    """G = d motion / d pose, 3x3 (docs/model.md "Motion")."""
    theta = pose[2]
    return np.array(
        [[1.0, 0.0, -d * np.sin(theta)], [0.0, 1.0, d * np.cos(theta)], [0.0, 0.0, 1.0]]
    )


def rotation(theta: float) -> Matrix:
    """Rot(theta) = [[c, -s, 0], [s, c, 0], [0, 0, 1]]: robot-frame (x, y, theta) to world frame."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def motion_noise_world(theta: float, R: Matrix) -> Matrix:
    """R_world = Rot(theta) R Rot(theta)^T, the robot-frame motion noise R in the world frame."""
    rot = rotation(theta)
    return rot @ R @ rot.T


def measure(pose: Pose, landmark: Point2D) -> Point2D:
    """z_hat = (wrap(atan2(dy, dx) - theta), sqrt(q)) (docs/model.md "Measurement").

    ``landmark`` (2,) gives (2,); landmarks (m, 2) give (m, 2)."""
    dx, dy = _offsets(pose, landmark)
    return np.stack([wrap(np.arctan2(dy, dx) - pose[2]), np.hypot(dx, dy)], axis=-1)


def measurement_jacobians(pose: Pose, landmark: Point2D) -> tuple[Matrix, Matrix]:
    """(H_p, H_l): d z_hat / d pose (2x3) and d z_hat / d landmark (2x2) (docs/model.md "Measurement").

    Landmarks (m, 2) give stacks (m, 2, 3) and (m, 2, 2)."""
    dx, dy = _offsets(pose, landmark)
    q = dx * dx + dy * dy
    r = np.sqrt(q)
    zero = np.zeros_like(q)
    H_pose = np.stack([np.stack([dy / q, -dx / q, zero - 1.0], -1), np.stack([-dx / r, -dy / r, zero], -1)], -2)
    H_landmark = np.stack([np.stack([-dy / q, dx / q], -1), np.stack([dx / r, dy / r], -1)], -2)
    return H_pose, H_landmark


def _offsets(pose: Pose, landmark: Point2D) -> tuple[Vector, Vector]:
    """(dx, dy) = landmark - robot position, for one landmark or a stack of them."""
    landmark = np.asarray(landmark, dtype=np.float64)
    return landmark[..., 0] - pose[0], landmark[..., 1] - pose[1]


def innovation(z: Point2D, z_hat: Point2D) -> Point2D:
    """nu = z - z_hat with the bearing part wrapped (docs/model.md "Measurement"); (2,) or (m, 2)."""
    nu = np.asarray(z, dtype=np.float64) - z_hat
    nu[..., 0] = wrap(nu[..., 0])
    return nu


def inverse_measure(pose: Pose, z: Point2D) -> Point2D:
    """l = (x + r cos(theta + beta), y + r sin(theta + beta)) (docs/model.md "Landmark initialisation")."""
    beta, r = z
    phi = pose[2] + beta
    return np.array([pose[0] + r * np.cos(phi), pose[1] + r * np.sin(phi)])


def inverse_measure_jacobians(pose: Pose, z: Point2D) -> tuple[Matrix, Matrix]:
    """(L_p, L_z): d l / d pose (2x3) and d l / d z (2x2) (docs/model.md "Landmark initialisation")."""
    beta, r = z
    phi = pose[2] + beta
    c, s = np.cos(phi), np.sin(phi)
    L_pose = np.array([[1.0, 0.0, -r * s], [0.0, 1.0, r * c]])
    L_z = np.array([[-r * s, c], [r * c, s]])
    return L_pose, L_z


#: The course's initial pose sigmas (docs/model.md "State").
POSE_SIGMAS = (0.02, 0.02, 0.1)


@dataclass(frozen=True)
class DriveTurn:
    """u = (d, alpha) with robot-frame noise R (docs/model.md "Motion")."""

    R: Matrix

    def move(self, pose: Pose, control: Control) -> tuple[Pose, Matrix, Matrix]:
        return (
            motion(pose, control.d, control.alpha),
            motion_jacobian(pose, control.d),
            motion_noise_world(pose[2], self.R),
        )


@dataclass(frozen=True)
class RangeBearing:
    """z = (beta, r) with noise Q per landmark (docs/model.md "Measurement")."""

    Q: Matrix
    components = (("bearing", True), ("range", False))  # (name, is an angle) of z's entries
    frame = ""

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        return (measure(pose, landmarks), *measurement_jacobians(pose, landmarks))

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        return innovation(z, z_hat)

    def initialise(self, pose: Pose, z: Point2D) -> tuple[Point2D, Matrix, Matrix]:
        return (inverse_measure(pose, z), *inverse_measure_jacobians(pose, z))

    def noise(self, measurement: Measurement) -> Matrix:
        return np.broadcast_to(self.Q, (len(measurement.z), 2, 2))

    def initialiser(self) -> Inverting:
        return Inverting(self)


def course_models(sigmas: Sigmas) -> Models:
    """Drive-then-turn controls and range-bearing measurements with the filter's R and Q."""
    return Models(DriveTurn(sigmas.R), RangeBearing(sigmas.Q))


#: The course format and the slamviz log: noise from the filter's sigmas, the course's prior.
COURSE = Family("course", course_models, noise_from_records=False, pose_sigmas=POSE_SIGMAS)
