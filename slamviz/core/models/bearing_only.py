"""Bearing-only SLAM (ALGORITHMS.md "Range-only and bearing-only landmarks"): the course's
drive-then-turn controls and the bearing beta = wrap(atan2(dy, dx) - theta) alone, as a camera
with no depth gives it.

Plain functions of plain arrays, tested against finite differences; the measurement model, whose
landmarks wait for delayed initialisation (``delayed.Delayed``) from a triangulation
(``triangulate``) once the rays' parallax is enough; and the family of data written in it (slamviz
logs with ``setting sensor bearing``: ``simulate --sensor bearing``), noise from the filter's
sigmas (sigma_beta; sigma_r is not used).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.models.course import POSE_SIGMAS, DriveTurn, measure, measurement_jacobians
from slamviz.core.models.delayed import Delayed, polar_placement
from slamviz.core.models.protocols import Family, Models
from slamviz.core.numerics import Matrix, Pose, wrap
from slamviz.core.records import Measurement
from slamviz.core.steps import Placement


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


@dataclass(frozen=True)
class Bearing:
    """z = beta with noise sigma_beta^2; a landmark waits until ``Delayed`` can place it from
    ``min_observations`` bearings with ``min_parallax`` (rad) between two of their rays."""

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
        return np.array([pose[:2], pose[:2] + length * np.array([np.cos(phi), np.sin(phi)])])

    def guess(self, poses: Matrix, z: Matrix) -> Matrix | None:
        """A first landmark position from bearings z (K, 1) taken at poses (K, 3), or None."""
        return triangulate(poses, z, self.min_parallax)

    def complete(self, landmark: int, pose: Pose, z: Matrix, Q: Matrix, l: Matrix, C: Matrix) -> Placement:
        """Along the bearing measured now (its noise Q), at the fit's depth rho = u^T (l - t) with
        the fit's variance along the ray, u^T C u."""
        phi = pose[2] + float(z[0])
        u = np.array([np.cos(phi), np.sin(phi)])
        return polar_placement(landmark, pose, phi, float(u @ (l - pose[:2])), float(Q[0, 0]), float(u @ C @ u), True)

    def initialiser(self) -> Delayed:
        return Delayed(self, self.min_observations)


def bearing_only_models(sigmas) -> Models:
    """Drive-then-turn controls with the filter's R, bearings with its sigma_beta."""
    return Models(DriveTurn(sigmas.R), Bearing(sigmas.sigma_beta**2))


#: slamviz logs of a bearing-only sensor: noise from the filter's sigmas, the course's prior.
BEARING_ONLY = Family("bearing-only", bearing_only_models, noise_from_records=False, pose_sigmas=POSE_SIGMAS)
