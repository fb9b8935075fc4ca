"""g2o's 2D text format with landmarks (gtsam's wheel ships such files), read and written.

    VERTEX_SE2 i x y theta                              an initial guess of pose i
    VERTEX_XY j x y                                     an initial guess of landmark j
    EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33   pose j = pose i (+) (dx, dy, dtheta)
    EDGE_SE2_XY i j x y I11 I12 I22                     pose i sees landmark j at (x, y), robot frame
    LANDMARK2 i j x y I11 I12 I22                       the same (gtsam's name for it)

The I's are the upper triangle, row by row, of the *information* matrix, the inverse of the
covariance: gtsam's ``readG2o`` reads EDGE_SE2 so (``NoiseFormatG2O``), as g2o reads both of its
edges. Pose ids and landmark ids are apart (gtsam's files let pose 15 see landmark 15).

A filter takes the poses in order, so the EDGE_SE2 lines must chain in file order (each from the
last pose reached to a new one: an edge back to a known pose, a loop closure, is refused); the
landmark edges of a pose, anywhere in the file (gtsam's files list them after all poses), make
one measurement of that pose, in file order. The vertices are checked but not used: the filter
starts from its own prior, as the models of iSAM files do (``isam.py``). Any other tag, 3D ones
included, is refused with its line. The records are those of the relative-pose model.
"""

from __future__ import annotations

import os
import re

import numpy as np

from slamviz.core.models.relative_pose import RELATIVE_POSE, relative_pose_models
from slamviz.core.records import Dataset, Measurement, Odometry, Record, read_only
from slamviz.dataset.text import numbers, read_lines, shown, token_rows, tokens_of, whole_number
from slamviz.errors import DataError

VERTEX_SE2, VERTEX_XY, EDGE_SE2, EDGE_SE2_XY, LANDMARK2 = "VERTEX_SE2", "VERTEX_XY", "EDGE_SE2", "EDGE_SE2_XY", "LANDMARK2"
VERTICES = (VERTEX_SE2, VERTEX_XY)
#: tokens per line, the tag included
TAGS = {VERTEX_SE2: 5, VERTEX_XY: 4, EDGE_SE2: 12, EDGE_SE2_XY: 8, LANDMARK2: 8}
#: What a g2o file's first tag looks like, 3D and unknown ones included (they are refused by line).
G2O_TAG = re.compile(r"(VERTEX|EDGE|PARAMS)[A-Z0-9_:]*|FIX|LANDMARK2")


def is_g2o(lines: list[str]) -> bool:
    """Whether the first line that is not blank starts with a g2o tag."""
    first = next((tokens for line in lines if (tokens := tokens_of(line))), [""])
    return G2O_TAG.fullmatch(first[0]) is not None


def parse_g2o(path: str | os.PathLike[str], lines: list[str] | None = None) -> Dataset:
    """Parse a 2D g2o file into a ``Dataset`` of ``Odometry`` and ``Measurement`` records.

    ``lines`` are the file's lines when the caller has read them already."""
    parser = _G2oParser(str(path))
    for line_no, tokens in token_rows(read_lines(path) if lines is None else lines):
        parser.line(line_no, tokens)
    return parser.dataset()


def symmetric_from_upper(upper: list[float], n: int) -> np.ndarray:
    """The symmetric n x n matrix whose upper triangle, row by row, is ``upper``."""
    M = np.zeros((n, n))
    M[np.triu_indices(n)] = upper
    return M + np.triu(M, 1).T


class _G2oParser:
    """Line-by-line state: the chain of poses, the odometry along it and the sightings by pose."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.chain: list[int] = []  # pose ids in the order the EDGE_SE2 lines reach them
        self.reached: set[int] = set()  # the same, to look up
        self.odometry: list[Odometry] = []
        self.sightings: dict[int, list[tuple[int, list[float], np.ndarray, int]]] = {}  # pose -> (landmark, z, cov, line)
        self.vertices: dict[tuple[str, int], int] = {}  # (tag, id) -> line
        self.covariances: dict[tuple[float, ...], np.ndarray] = {}  # files repeat a few matrices

    def line(self, line_no: int, tokens: list[str]) -> None:
        tag = tokens[0]
        if tag not in TAGS:
            raise DataError(self.name, line_no, f"expected a 2D g2o tag ({', '.join(TAGS)}), found {shown(tag)}")
        if len(tokens) != TAGS[tag]:
            raise DataError(self.name, line_no, f"expected {TAGS[tag] - 1} fields after {tag}, found {len(tokens) - 1}")
        ids = 1 if tag in VERTICES else 2  # a vertex's id, or an edge's two
        i, *j = (whole_number(self.name, line_no, t, field) for field, t in enumerate(tokens[1 : 1 + ids], start=2))
        values = numbers(self.name, line_no, tokens[1 + ids :], first_field=2 + ids)
        if tag == EDGE_SE2:
            self._edge(line_no, i, j[0], values)
        elif j:
            self._sighting(line_no, i, j[0], values)
        elif (tag, i) in self.vertices:
            raise DataError(self.name, line_no, f"expected each vertex once, found {tag} {i} again (line {self.vertices[tag, i]})")
        else:
            self.vertices[tag, i] = line_no

    def _edge(self, line_no: int, i: int, j: int, values: list[float]) -> None:
        if not self.chain:
            self.chain.append(i)
            self.reached.add(i)
        if i != self.chain[-1]:
            raise DataError(self.name, line_no, f"expected pose {self.chain[-1]} (the last pose reached) in field 2, found {i}")
        if j in self.reached:
            raise DataError(
                self.name, line_no, f"expected a new pose in field 3, found pose {j} again (a loop closure: a filter cannot use it)"
            )
        cov = self._covariance(line_no, values[3:], 3)
        self.odometry.append(Odometry(read_only(np.array(values[:3])), cov, line_no))
        self.chain.append(j)
        self.reached.add(j)

    def _sighting(self, line_no: int, i: int, j: int, values: list[float]) -> None:
        seen = self.sightings.setdefault(i, [])
        if any(landmark == j for landmark, *_ in seen):
            raise DataError(self.name, line_no, f"expected one observation of landmark {j} per pose, found two")
        seen.append((j, values[:2], self._covariance(line_no, values[2:], 2), line_no))

    def _covariance(self, line_no: int, upper: list[float], n: int) -> np.ndarray:
        """The covariance: the inverse of the information matrix given by its upper triangle, which
        must be positive definite. Equal lines share one read-only array."""
        if (known := self.covariances.get(tuple(upper))) is not None:
            return known
        information = symmetric_from_upper(upper, n)
        if np.any(np.linalg.eigvalsh(information) <= 0):
            found = " ".join(f"{v:.6g}" for v in upper)
            raise DataError(self.name, line_no, f"expected a positive definite information matrix, found {found}")
        cov = read_only(np.linalg.inv(information))
        self.covariances[tuple(upper)] = cov
        return cov

    def _measurement(self, pose: int) -> Measurement:
        """The sightings of ``pose`` as one measurement (of no landmark if it has none)."""
        seen = self.sightings.pop(pose, [])
        z = read_only(np.array([z for _, z, _, _ in seen], dtype=np.float64).reshape(-1, 2))
        cov = read_only(np.array([c for _, _, c, _ in seen]).reshape(-1, 2, 2))
        return Measurement(tuple(j for j, *_ in seen), z, seen[0][3] if seen else 0, cov)

    def dataset(self) -> Dataset:
        # Without EDGE_SE2 lines, the one pose is the first one that sees something.
        chain = self.chain or list(self.sightings)[:1]
        if not chain:
            raise DataError(self.name, None, "expected EDGE_SE2 or landmark edges (EDGE_SE2_XY, LANDMARK2), found none")
        k = len({j for seen in self.sightings.values() for j, *_ in seen})
        first = self._measurement(chain[0])
        records: list[Record] = []
        for odometry, pose in zip(self.odometry, chain[1:]):
            records.append(odometry)
            if (seen := self._measurement(pose)).landmark_ids:
                records.append(seen)
        if self.sightings:  # left over: sightings from a pose the chain does not reach
            line, pose = min((seen[0][3], pose) for pose, seen in self.sightings.items())
            raise DataError(self.name, line, f"expected a pose the EDGE_SE2 lines reach in field 2, found pose {pose}")
        return Dataset(self.name, "g2o", k, first, tuple(records), model=RELATIVE_POSE.name)


def format_g2o(dataset: Dataset) -> str:
    """The g2o text of a relative-pose dataset (iSAM, g2o): a VERTEX_SE2 per pose (dead reckoning
    from the origin) and a VERTEX_XY per landmark (at its first sighting), the initial guesses g2o
    needs; then in time order an EDGE_SE2 per odometry record and an EDGE_SE2_XY per observation,
    each with its information matrix (full float precision).

    Landmarks keep their ids; poses are numbered from the first id above them, so that the two
    never share one (g2o has a single id space). ``ValueError`` for data in another model: a
    bearing or range is no robot-frame point, and a drive-then-turn control's noise is not an
    EDGE_SE2's (``studies.factors``), so such an edge would hold a linearisation of the filter's
    problem, not the problem; ``slamviz compare`` solves the problem itself."""
    if dataset.model != RELATIVE_POSE.name:
        raise ValueError(f"g2o's 2D edges carry relative poses and robot-frame points, not the {dataset.model} model's "
                         "records (written as them, they would only be linearised at a guess); 'slamviz compare' "
                         "solves this data's own factor graph against the EKF")
    models = relative_pose_models(None)
    measurements = [r for r in (dataset.first, *dataset.records) if isinstance(r, Measurement)]
    base = max((j + 1 for r in measurements for j in r.landmark_ids), default=0)
    poses = models.dead_reckoning(np.zeros(3), dataset.records)
    vertices = [f"{VERTEX_SE2} {base + k} {_numbers(p)}" for k, p in enumerate(poses)]
    edges, first_seen = [], {}
    k = 0
    for record in (dataset.first, *dataset.records):
        if isinstance(record, Odometry):
            edges.append(f"{EDGE_SE2} {base + k} {base + k + 1} {_numbers(record.delta)} {_information(record.cov)}")
            k += 1
            continue
        for j, z, cov, point in zip(record.landmark_ids, record.z, record.cov, models.points(poses[k], record)):
            first_seen.setdefault(j, point)
            edges.append(f"{EDGE_SE2_XY} {base + k} {j} {_numbers(z)} {_information(cov)}")
    vertices += [f"{VERTEX_XY} {j} {_numbers(point)}" for j, point in sorted(first_seen.items())]
    return "\n".join(vertices + edges) + "\n"


def _numbers(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values)


def _information(cov: np.ndarray) -> str:
    """The upper triangle, row by row, of cov^-1."""
    return _numbers(np.linalg.inv(cov)[np.triu_indices(len(cov))])
