"""Generate runs with known ground truth from the models of ../shared/MODEL.md.

The true robot follows the motion model with noise drawn from R (robot frame, rotated into the
world); every measurement is the measurement model of the true state plus noise drawn from Q.
The same seed gives the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.dataset import Control, Measurement, Record
from slamviz.engine import Sigmas
from slamviz.models import Matrix, measure, motion, rotation, wrap

#: The course's ground-truth landmarks (MODEL.md "Evaluation").
COURSE_LANDMARKS = ((3.0, 6.0), (3.0, 12.0), (7.0, 8.0), (7.0, 14.0), (11.0, 6.0), (11.0, 12.0))
DEFAULT_SEED = 16833


def course_controls() -> list[tuple[float, float]]:
    """The course's drive: 3 m straight four times, then 1 m and a 60 degree left turn; five
    times round, then four more straight legs (29 controls, as in the course file)."""
    leg = [(3.0, 0.0)] * 4
    return (leg + [(1.0, np.pi / 3)]) * 5 + leg


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated run: the records a filter sees and the truth behind them."""

    first: Measurement
    records: tuple[Record, ...]
    true_poses: Matrix  # (controls + 1, 3): the start, then the pose after each control
    landmarks: Matrix  # (k, 2)


def simulate_course(
    sigmas: Sigmas = Sigmas(), seed: int = DEFAULT_SEED, start: tuple[float, float, float] = (0, 0, 0)
) -> Simulation:
    """The course run: every landmark measured at the start and after every control."""
    rng = np.random.default_rng(seed)
    landmarks = np.array(COURSE_LANDMARKS)
    sensor_sigma = np.array([sigmas.sigma_beta, sigmas.sigma_r])
    line = 1

    def observe(pose: np.ndarray) -> Measurement:
        z = np.array([measure(pose, l) for l in landmarks])
        z += rng.normal(size=z.shape) * sensor_sigma
        z[:, 0] = wrap(z[:, 0])
        z.flags.writeable = False
        return Measurement(tuple(range(len(landmarks))), z, line)

    pose = np.array(start, dtype=np.float64)
    poses = [pose]
    first = observe(pose)
    records: list[Record] = []
    motion_sigma = np.sqrt(np.diag(sigmas.R))
    for d, alpha in course_controls():
        line += 1
        records.append(Control(d, alpha, line))
        noise = rotation(pose[2]) @ (rng.normal(size=3) * motion_sigma)
        pose = motion(pose, d, alpha) + noise
        pose[2] = wrap(pose[2])
        poses.append(pose)
        line += 1
        records.append(observe(pose))
    return Simulation(first, tuple(records), np.array(poses), landmarks)
