"""Range-only SLAM (ALGORITHMS.md "Range-only and bearing-only landmarks"): relative-pose odometry
and the range r = |l - t| to a beacon, t = (x, y) the robot's position.

Plain functions of plain arrays, tested against finite differences; the measurement model, whose
landmarks wait for delayed initialisation (``delayed.Delayed``) from a multilateration
(``multilaterate``); and the family of data written in it (the CMU Plaza datasets), each record
bringing its own noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.models.course import measure, measurement_jacobians
from slamviz.core.models.delayed import Delayed, polar_placement
from slamviz.core.models.protocols import Family, Models
from slamviz.core.models.relative_pose import RelativePose
from slamviz.core.numerics import Matrix, Pose
from slamviz.core.records import Measurement
from slamviz.core.steps import Placement


def measure_range(pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
    """(z_hat, H_p, H_l) for landmarks (m, 2): the range row of the range-bearing model (docs/model.md
    "Measurement"), r = |l - t| with H_p = [-(l - t)^T / r, 0] and H_l = (l - t)^T / r:
    (m, 1), (m, 1, 3), (m, 1, 2)."""
    landmarks = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    H_pose, H_landmark = measurement_jacobians(pose, landmarks)
    return measure(pose, landmarks)[:, 1:], H_pose[:, 1:], H_landmark[:, 1:]


def multilaterate(positions: Matrix, ranges: Matrix, min_baseline: float) -> Matrix | None:
    """The point l (2,) at ranges r_k from positions t_k (K, 2), by linear least squares on the
    range equations subtracted from the first: 2 (t_k - t_0)^T l = r_0^2 - r_k^2 + |t_k|^2 - |t_0|^2.
    None when the positions span less than ``min_baseline`` (m) across their line (the smallest
    singular value of the differences): two mirror images would fit equally."""
    t, r = np.asarray(positions, dtype=np.float64), np.asarray(ranges, dtype=np.float64).ravel()
    A = 2 * (t[1:] - t[0])
    if len(A) < 2 or np.linalg.svd(t - t.mean(axis=0), compute_uv=False)[-1] < min_baseline:
        return None
    b = r[0] ** 2 - r[1:] ** 2 + np.sum(t[1:] ** 2, axis=1) - np.sum(t[0] ** 2)
    return np.linalg.lstsq(A, b, rcond=None)[0]


@dataclass(frozen=True)
class Range:
    """z = r, noise ``Measurement.cov`` (m, 1, 1); a landmark waits until ``Delayed`` can place it
    from ``min_observations`` ranges whose positions span ``min_baseline`` metres across."""

    components = (("range", False),)  # (name, is an angle) of z's entries
    frame = ""
    sighting = "range rings around the robot"
    min_observations: int = 6
    min_baseline: float = 3.0

    def predict(self, pose: Pose, landmarks: Matrix) -> tuple[Matrix, Matrix, Matrix]:
        return measure_range(pose, landmarks)

    def innovation(self, z: Matrix, z_hat: Matrix) -> Matrix:
        return np.asarray(z, dtype=np.float64) - z_hat

    def noise(self, measurement: Measurement) -> Matrix:
        if measurement.cov is None:
            raise ValueError(f"line {measurement.line}: ranges need their variance")
        return measurement.cov

    def locus(self, pose: Pose, z: Matrix) -> Matrix:
        """The circle of radius r around the robot."""
        t = np.linspace(0.0, 2 * np.pi, 97)
        return pose[:2] + float(z[0]) * np.column_stack([np.cos(t), np.sin(t)])

    def guess(self, poses: Matrix, z: Matrix) -> Matrix | None:
        """A first landmark position from ranges z (K, 1) taken at poses (K, 3), or None."""
        return multilaterate(poses[:, :2], z, self.min_baseline)

    def complete(self, landmark: int, pose: Pose, z: Matrix, Q: Matrix, l: Matrix, C: Matrix) -> Placement:
        """At the range measured now (its noise Q), in the fit's direction from the robot, with the
        fit's variance across it (n^T C n / |l - t|^2 in angle)."""
        offset = l - pose[:2]
        phi, distance = float(np.arctan2(offset[1], offset[0])), float(np.hypot(*offset))
        n = np.array([-np.sin(phi), np.cos(phi)])
        return polar_placement(landmark, pose, phi, float(z[0]), float(n @ C @ n) / distance**2, float(Q[0, 0]), False)

    def initialiser(self) -> Delayed:
        return Delayed(self, self.min_observations)


def range_only_models(sigmas: object) -> Models:
    """Relative-pose odometry and ranges; the noise is each record's (``sigmas`` are not used)."""
    return Models(RelativePose(), Range())


#: The first pose is the map's origin, known to a millimetre and a milliradian (as Victoria Park).
RANGE_ONLY = Family("range-only", range_only_models, noise_from_records=True, pose_sigmas=(1e-3, 1e-3, 1e-3))
