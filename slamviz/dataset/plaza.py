"""The CMU Plaza range-only datasets (Djugash and Singh) as gtsam's wheel ships them: ``plaza1`` and
``plaza2`` by name.

    PlazaN_DR.txt   t, distance travelled (m), heading change (rad): the odometry Pose2(d, 0, dtheta)
    PlazaN_TD.txt   t, sender id, beacon id, range (m)
    PlazaN_.mat     GT (t, x, y, theta): the true poses, one before and one after each DR row;
                    TL (beacon id, x, y): the true beacons

Records are in time order (odometry first at equal times), every range a measurement of its own;
the first record is an empty measurement at the start. Everything is expressed in the frame of the
first true pose (its heading along the direction of travel, ``_travel_headings``), where the filter starts (as Victoria Park's first pose is its map's origin), so the
estimate and the truth compare without alignment.

The noise is this module's choice, written into each record (the filter's sigmas do not apply):
per odometry row sigma (along, across, heading) = ``ODOMETRY_SIGMAS``, each range ``RANGE_SIGMA``.
The ranges are biased (about +2.8 m against the truth, spread 1.2 to 1.6 m): the range sigma covers
the spread and the bias together; nothing is estimated from the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slamviz.core.models.range_only import RANGE_ONLY
from slamviz.core.models.relative_pose import measure_point
from slamviz.core.numerics import wrap
from slamviz.core.records import Dataset, Measurement, Odometry, Record, Truth, read_only
from slamviz.errors import DataError

ODOMETRY_SIGMAS = {"plaza1": (0.02, 0.01, 0.002), "plaza2": (0.02, 0.01, 0.002)}  # per DR row: m, m, rad
NAMES = tuple(ODOMETRY_SIGMAS)  # the named datasets this module reads
RANGE_SIGMA = 1.5  # m


def parse_plaza(name: str, dr_path: Path) -> Dataset:
    """The Plaza dataset ``name`` whose DR file is ``dr_path`` (TD and .mat beside it)."""
    from scipy.io import loadmat  # only for these files

    stem = dr_path.name.removesuffix("_DR.txt")
    td_path, mat_path = dr_path.with_name(f"{stem}_TD.txt"), dr_path.with_name(f"{stem}_.mat")
    for path in (td_path, mat_path):
        if not path.is_file():
            raise DataError(str(path), None, f"{name} needs this file beside {dr_path.name}")
    odometry, ranges = np.loadtxt(dr_path, ndmin=2), np.loadtxt(td_path, ndmin=2)
    mat = loadmat(mat_path)
    poses = _travel_headings(mat["GT"][:, 1:4])
    origin = poses[0]
    poses = _in_frame(poses, origin)
    beacons = {int(b): measure_point(origin, np.array([x, y])) for b, x, y in mat["TL"]}
    cov = read_only(np.diag(np.square(ODOMETRY_SIGMAS[name])))
    range_cov = read_only(np.full((1, 1, 1), RANGE_SIGMA**2))
    events = sorted([(t, 0, i) for i, t in enumerate(odometry[:, 0])] + [(t, 1, i) for i, t in enumerate(ranges[:, 0])])
    records: list[Record] = []
    truth_poses, moved = [poses[0]], 0
    for _, kind, i in events:
        if kind == 0:
            d, dtheta = odometry[i, 1:3]
            records.append(Odometry(read_only(np.array([d, 0.0, dtheta])), cov, i + 1))
            moved = i + 1
        else:
            z = read_only(np.array([[ranges[i, 3]]]))
            records.append(Measurement((int(ranges[i, 2]),), z, i + 1, range_cov))
        truth_poses.append(poses[moved])
    first = Measurement((), read_only(np.zeros((0, 1))), 0, read_only(np.zeros((0, 1, 1))))
    truth = Truth(beacons, read_only(np.array(truth_poses)))
    return Dataset(str(dr_path), "plaza", len(beacons), first, tuple(records), truth, model=RANGE_ONLY.name)


def _travel_headings(poses: np.ndarray) -> np.ndarray:
    """The true poses with headings along the direction of travel: Plaza2's GT headings point
    backwards. The offset is the median angle from heading to the truth's own direction of
    travel, rounded to a quarter turn (0 for Plaza1, pi for Plaza2)."""
    step = np.diff(poses[:, :2], axis=0)
    moving = np.hypot(step[:, 0], step[:, 1]) > 0.05
    offset = np.median(wrap(np.arctan2(step[moving, 1], step[moving, 0]) - poses[:-1][moving, 2]))
    turned = poses.copy()
    turned[:, 2] += np.round(offset / (np.pi / 2)) * (np.pi / 2)
    return turned


def _in_frame(poses: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Poses (n, 3) expressed in the frame of the pose ``origin``: Rot(-theta0) (t - t0) (the
    Victoria Park model's robot-frame point), theta - theta0."""
    return np.column_stack([measure_point(origin, poses[:, :2]), poses[:, 2] - origin[2]])
