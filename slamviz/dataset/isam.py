"""The iSAM text format of Victoria Park and similar datasets (as gtsam's ``load2D`` reads it).

    ODOMETRY i j dx dy dtheta c11 c12 c13 c22 c23 c33   pose j = pose i (+) (dx, dy, dtheta)
    LANDMARK i j x y c11 c12 c22                        pose i sees landmark j at (x, y), robot frame

The c's are the upper triangle, row by row, of the 3x3 covariance of (dx, dy, dtheta) and of the
2x2 covariance of (x, y): gtsam reads these ODOMETRY values as a covariance in this layout
("NoiseFormatCOV", chosen automatically for Victoria Park). A filter takes the poses in order,
so ODOMETRY lines must chain (0 1, 1 2, ...: each from the current pose to a pose not seen
before; Victoria Park skips the ids its landmarks use) and a LANDMARK line must name the current
pose. The LANDMARK lines of one pose make one measurement; the first pose may have none.
"""

from __future__ import annotations

import os

import numpy as np

from slamviz.core.models.relative_pose import RELATIVE_POSE
from slamviz.core.records import Dataset, Measurement, Odometry, Record, read_only
from slamviz.dataset.text import numbers, read_lines, shown, token_rows, tokens_of, whole_number
from slamviz.errors import DataError

TAGS = {"ODOMETRY": 12, "LANDMARK": 8}  # tokens per line, the tag included


def is_isam(lines: list[str]) -> bool:
    """Whether the first line that is not blank starts with an iSAM tag."""
    first = next((tokens for line in lines if (tokens := tokens_of(line))), [""])
    return first[0] in TAGS


def parse_isam(path: str | os.PathLike[str], lines: list[str] | None = None) -> Dataset:
    """Parse an iSAM file into a ``Dataset`` of ``Odometry`` and ``Measurement`` records.

    ``lines`` are the file's lines when the caller has read them already."""
    name = str(path)
    parser = _IsamParser(name)
    for line_no, tokens in token_rows(read_lines(path) if lines is None else lines):
        parser.line(line_no, tokens)
    return parser.dataset()


class _IsamParser:
    """Line-by-line state: the current pose and the observations it has collected."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.pose = 0
        self.poses = {0}
        self.records: list[Record] = []
        self.seen: list[tuple[int, list[float], np.ndarray, int]] = []  # (landmark, z, cov, line)
        self.first: Measurement | None = None
        self.landmarks: set[int] = set()
        self.covariances: dict[tuple[float, ...], np.ndarray] = {}  # files repeat a few matrices

    def line(self, line_no: int, tokens: list[str]) -> None:
        tag = tokens[0]
        if tag not in TAGS:
            raise DataError(self.name, line_no, f"expected ODOMETRY or LANDMARK, found {shown(tag)}")
        if len(tokens) != TAGS[tag]:
            raise DataError(
                self.name, line_no, f"expected {TAGS[tag] - 1} fields after {tag}, found {len(tokens) - 1}"
            )
        i, j = (whole_number(self.name, line_no, token, field) for field, token in enumerate(tokens[1:3], start=2))
        values = numbers(self.name, line_no, tokens[3:], first_field=4)
        if i != self.pose:
            raise DataError(
                self.name, line_no, f"expected pose {self.pose} (the current pose) in field 2, found {i}"
            )
        if tag == "ODOMETRY":
            self._odometry(line_no, j, values)
        else:
            self._landmark(line_no, j, values)

    def _odometry(self, line_no: int, j: int, values: list[float]) -> None:
        if j in self.poses:
            raise DataError(self.name, line_no, f"expected a new pose in field 3, found pose {j} again")
        self._close_measurement()
        cov = self._covariance(line_no, values[3:], 3)
        self.records.append(Odometry(read_only(np.array(values[:3])), cov, line_no))
        self.pose = j
        self.poses.add(j)

    def _landmark(self, line_no: int, j: int, values: list[float]) -> None:
        if any(landmark == j for landmark, *_ in self.seen):
            raise DataError(self.name, line_no, f"expected one observation of landmark {j} per pose, found two")
        self.seen.append((j, values[:2], self._covariance(line_no, values[2:], 2), line_no))
        self.landmarks.add(j)

    def _covariance(self, line_no: int, upper: list[float], n: int) -> np.ndarray:
        """The symmetric n x n matrix from its upper triangle, row by row; positive definite.
        Equal lines share one read-only array."""
        if (known := self.covariances.get(tuple(upper))) is not None:
            return known
        cov = np.zeros((n, n))
        cov[np.triu_indices(n)] = upper
        cov = cov + np.triu(cov, 1).T
        if np.any(np.linalg.eigvalsh(cov) <= 0):
            raise DataError(self.name, line_no, f"expected a positive definite covariance, found {upper}")
        self.covariances[tuple(upper)] = read_only(cov)
        return cov

    def _close_measurement(self) -> None:
        """The observations of the pose being left, as one measurement (pose 0's: the first)."""
        ids = tuple(j for j, *_ in self.seen)
        z = read_only(np.array([z for _, z, _, _ in self.seen], dtype=np.float64).reshape(-1, 2))
        cov = read_only(np.array([c for *_, c, _ in self.seen]).reshape(-1, 2, 2))
        line = self.seen[0][3] if self.seen else None
        self.seen = []
        if self.first is None:
            self.first = Measurement(ids, z, line or 0, cov)
        elif ids:
            self.records.append(Measurement(ids, z, line, cov))

    def dataset(self) -> Dataset:
        self._close_measurement()
        if not self.records and not self.first.landmark_ids:
            raise DataError(self.name, None, "expected ODOMETRY or LANDMARK lines, found none")
        return Dataset(self.name, "isam", len(self.landmarks), self.first, tuple(self.records), model=RELATIVE_POSE.name)
