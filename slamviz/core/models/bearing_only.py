"""Bearing-only SLAM (ALGORITHMS.md "Range-only and bearing-only landmarks"): the course's
drive-then-turn controls and the bearing beta = wrap(atan2(dy, dx) - theta) alone, as a camera
with no depth gives it.

Plain functions of plain arrays, tested against finite differences; the measurement model, whose
landmarks enter anchored (``anchored.Anchors``) as the line of their first ray (``ray_line``) and
become the point where a later ray meets it (``meet``) once the parallax is enough; and the family
of data written in it (slamviz logs with ``setting sensor bearing``: ``simulate --sensor bearing``),
noise from the filter's sigmas (sigma_beta; sigma_r is not used). ``triangulate`` gives the batch
smoother (``studies.factors``) its first guesses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.models.anchored import Anchors
from slamviz.core.models.course import POSE_SIGMAS, DriveTurn, measure, measurement_jacobians
from slamviz.core.models.protocols import Family, Models
from slamviz.core.numerics import Matrix, Pose, Vector, wrap
from slamviz.core.records import Measurement


def measure_bearing(pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
    """(z_hat, H_p, H_l) for landmarks (m, 2): the bearing row of the range-bearing model
    (docs/model.md "Measurement"), (m, 1), (m, 1, 3), (m, 1, 2)."""
    landmarks = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    H_pose, H_landmark = measurement_jacobians(pose, landmarks)
    return measure(pose, landmarks)[:, :1], H_pose[:, :1], H_landmark[:, :1]


def triangulate(poses: Matrix, bearings: Matrix, min_parallax: float) -> Matrix | None:
    """The point l (2,) on every ray from t_k at angle phi_k = theta_k + beta_k, by linear least
    squares on sin(phi_k) (l_x - x_k) - cos(phi_k) (l_y - y_k) = 0. None when no two rays are
    ``min_parallax`` (rad) apart, or when l is behind a ray."""
    poses = np.asarray(poses, dtype=np.float64)
    phi = poses[:, 2] + np.asarray(bearings, dtype=np.float64).ravel()
    spread = np.abs(wrap(phi[:, None] - phi[None, :]))
    if spread.max(initial=0.0) < min_parallax:
        return None
    A = np.column_stack([np.sin(phi), -np.cos(phi)])
    l = np.linalg.lstsq(A, np.sum(A * poses[:, :2], axis=1), rcond=None)[0]
    ahead = (l[0] - poses[:, 0]) * np.cos(phi) + (l[1] - poses[:, 1]) * np.sin(phi)
    return l if np.all(ahead > 0) else None


def _normal(phi: float) -> Vector:
    return np.array([-np.sin(phi), np.cos(phi)])


def _direction(phi: float) -> Vector:
    return np.array([np.cos(phi), np.sin(phi)])


def ray_line(pose: Pose, beta: float) -> tuple[Vector, Matrix, Matrix]:
    """The line a = (phi, c) of the ray from ``pose`` at bearing beta: phi = theta + beta, c = n^T t
    with n = (-sin phi, cos phi) (the points l with n^T l = c), with da/dp (2, 3) and da/dbeta (2, 1)."""
    phi = pose[2] + beta
    n, along = _normal(phi), -_direction(phi) @ pose[:2]  # dc/dphi = -u^T t
    G_pose = np.array([[0.0, 0.0, 1.0], [n[0], n[1], along]])
    return np.array([phi, n @ pose[:2]]), G_pose, np.array([[1.0], [along]])


def meet(a: Vector, origin: Vector, pose: Pose, beta: float, min_parallax: float) -> tuple[Vector, Matrix, Matrix, Matrix] | None:
    """The point l where line a = (phi_1, c_1) of a ray from ``origin`` meets the ray from ``pose``
    at bearing beta: A l = (c_1, c_2), A = [n_1^T; n_2^T], with

        dl/dphi_1 = A^-1 e_1 u_1^T l,  dl/dc_1 = A^-1 e_1,  dl/dt = A^-1 e_2 n_2^T,
        dl/dtheta = dl/dbeta = A^-1 e_2 u_2^T (l - t)

    (u = (cos phi, sin phi)): (l, F_a, F_p, F_z). None when the rays are less than
    ``min_parallax`` (rad) apart, or when l is behind either."""
    phi_1, phi_2 = float(a[0]), pose[2] + beta
    if abs(wrap(phi_2 - phi_1)) < min_parallax:
        return None
    A_inv = np.linalg.inv(np.array([_normal(phi_1), _normal(phi_2)]))
    t = pose[:2]
    l = A_inv @ np.array([a[1], _normal(phi_2) @ t])
    u_1, u_2 = _direction(phi_1), _direction(phi_2)
    depth = u_2 @ (l - t)
    if u_1 @ (l - origin) <= 0 or depth <= 0:
        return None
    first, second = A_inv[:, 0], A_inv[:, 1]
    F_a = np.column_stack([first * (u_1 @ l), first])
    F_pose = np.column_stack([np.outer(second, _normal(phi_2)), second * depth])
    return l, F_a, F_pose, (second * depth)[:, None]


PARALLAX_SHARE = 0.1  # two rays meet once the angle between them is known to this share of itself


@dataclass(frozen=True)
class Bearing:
    """z = beta with noise sigma_beta^2; a landmark enters as its first ray's line and becomes a
    point once a later ray meets it ``min_parallax`` (rad) or more apart (``anchored.Anchors``);
    the batch smoother starts it from ``min_observations`` bearings (``guess``)."""

    variance: float
    components = (("bearing", True),)  # (name, is an angle) of z's entries
    frame = ""
    sighting = "bearing rays from the robot"
    min_observations: int = 3
    min_parallax: float = np.radians(5.0)

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        return measure_bearing(pose, landmarks)

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        return wrap(np.asarray(z, dtype=np.float64) - z_hat)

    def noise(self, measurement: Measurement) -> Matrix:
        return np.full((len(measurement.z), 1, 1), self.variance)

    def locus(self, pose: Pose, z: Matrix, length: float = 50.0) -> Matrix:
        """The ray from the robot along the bearing, ``length`` metres of it."""
        phi = pose[2] + float(z[0])
        return np.array([pose[:2], pose[:2] + length * _direction(phi)])

    def guess(self, poses: Matrix, z: Matrix) -> Matrix | None:
        """A first landmark position from bearings z (K, 1) taken at poses (K, 3), or None."""
        return triangulate(poses, z, self.min_parallax)

    def anchor(self, pose: Pose, z: Vector) -> tuple[Vector, Matrix, Matrix]:
        return ray_line(pose, float(z[0]))

    def drawn(self, a: Vector, origin: Vector) -> Matrix:
        """The first ray: from ``origin`` along the line's direction phi."""
        return self.locus(np.r_[origin, a[0]], np.zeros(1))

    def resolve(
        self, a: Vector, origin: Vector, pose: Pose, joint: Matrix, z: Vector, Q: Matrix
    ) -> tuple[Vector, Matrix, Matrix, Matrix] | None:
        """``meet``, with the rays at least ``min_parallax`` apart and the angle between them,
        phi_2 - phi_1 = theta + beta - phi_1, known to ``PARALLAX_SHARE`` of itself: f bends with
        that angle's error over the angle, so its doubt must not move the point far."""
        doubt = np.sqrt(max(joint[2, 2] + joint[3, 3] - 2 * joint[2, 3] + Q[0, 0], 0.0))
        return meet(a, origin, pose, float(z[0]), max(self.min_parallax, doubt / PARALLAX_SHARE))

    def initialiser(self) -> Anchors:
        return Anchors(self)


def bearing_only_models(sigmas) -> Models:
    """Drive-then-turn controls with the filter's R, bearings with its sigma_beta."""
    return Models(DriveTurn(sigmas.R), Bearing(sigmas.sigma_beta**2))


#: slamviz logs of a bearing-only sensor: noise from the filter's sigmas, the course's prior.
BEARING_ONLY = Family("bearing-only", bearing_only_models, noise_from_records=False, pose_sigmas=POSE_SIGMAS)
