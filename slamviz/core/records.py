"""The typed records every data format parses into; nothing downstream sees text."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from slamviz.core.reprs import ids_text, numbers_text, path_text


@dataclass(frozen=True)
class Control:
    """Odometry u = (d, alpha): drive d along the heading, then turn alpha (docs/model.md "Motion")."""

    d: float
    alpha: float
    line: int


@dataclass(frozen=True, eq=False)
class Odometry:
    """A relative pose delta = (dx, dy, dtheta) in the robot frame, composed with the pose,
    and its covariance ``cov`` (3x3) (docs/datasets.md, "Victoria Park")."""

    delta: npt.NDArray[np.float64] = field(repr=False)
    cov: npt.NDArray[np.float64] = field(repr=False)
    line: int

    def __repr__(self) -> str:
        return f"Odometry(delta={numbers_text(self.delta)}, line={self.line})"


@dataclass(frozen=True, eq=False)
class Measurement:
    """Observations z of the landmarks ``landmark_ids``, or a scan: returns whose landmarks the
    data does not say (``landmark_ids`` None), for a filter that associates them itself.

    ``z`` has shape (m, 2), one row per return, in file order: range-bearing (beta, r) for the
    course model, the point (x, y) in the robot frame for the Victoria Park model. ``cov``
    (m, 2, 2) is each row's noise when the file gives it (else the filter's Q). A scan's
    ``sources`` are the true landmark of each return (None: clutter) when the file records them
    (``simulate --hide-ids``): ground truth, for scoring associations, never for making them.
    """

    landmark_ids: tuple[int, ...] | None
    z: npt.NDArray[np.float64] = field(repr=False)
    line: int
    cov: npt.NDArray[np.float64] | None = field(default=None, repr=False)
    sources: tuple[int | None, ...] | None = field(default=None, repr=False)

    @property
    def identified(self) -> bool:
        """Whether the data says which landmark each row observes."""
        return self.landmark_ids is not None

    def __repr__(self) -> str:
        ids = f"landmark_ids={ids_text(self.landmark_ids)}" if self.identified else f"scan of {len(self.z)} returns"
        return f"Measurement({ids}, line={self.line})"


Motion = Control | Odometry
Record = Control | Odometry | Measurement


@dataclass(frozen=True, eq=False)
class Truth:
    """Ground truth: landmark positions by id and, when known, the true pose at every step.

    ``poses`` has shape (steps, 3): row 0 is the pose of the first measurement, row i the pose
    after record i (a control moves it; a measurement is taken where the robot is).
    """

    landmarks: dict[int, npt.NDArray[np.float64]]
    poses: npt.NDArray[np.float64] | None = None

    def positions(self, ids: tuple[int, ...] | list[int]) -> npt.NDArray[np.float64]:
        """True positions (m, 2) of the landmarks ``ids``."""
        return np.array([self.landmarks[j] for j in ids]).reshape(-1, 2)

    def __repr__(self) -> str:
        poses = "" if self.poses is None else f", poses={len(self.poses)}"
        return f"Truth(landmarks={len(self.landmarks)}{poses})"


@dataclass(frozen=True, eq=False)
class Dataset:
    """A parsed data file: its format, k landmarks, the first measurement and the records after it.

    What the format implies is said here, by the parser, so nothing downstream compares format
    names: ``model`` names the model family the records are written in (``core.models.FAMILIES``);
    ``course_layout`` says that every measurement observes all k landmarks in one fixed order,
    the shapes the course's own functions take.
    """

    path: str
    format: str
    k: int
    first: Measurement
    records: tuple[Record, ...]
    truth: Truth | None = None
    settings: dict[str, str] = field(default_factory=dict)
    model: str = "course"
    course_layout: bool = False

    @property
    def controls(self) -> int:
        return sum(not isinstance(r, Measurement) for r in self.records)

    def __repr__(self) -> str:
        controls = self.controls
        model = "" if self.model == "course" else f", model={self.model!r}"
        return (f"Dataset({path_text(self.path)}, format={self.format!r}{model}, records={len(self.records)}, "
                f"controls={controls}, measurements={len(self.records) - controls}, landmarks={self.k}, truth={self.truth!r})")

    @property
    def identified(self) -> bool:
        """Whether every measurement says which landmark each of its rows observes (no scans)."""
        return all(r.identified for r in (self.first, *self.records) if isinstance(r, Measurement))


def read_only(a: np.ndarray) -> np.ndarray:
    """``a`` itself, made read-only: records cannot change after parsing."""
    a.flags.writeable = False
    return a


def measurement(ids: tuple[int, ...] | None, values: list[float] | np.ndarray, line: int,
                sources: tuple[int | None, ...] | None = None) -> Measurement:
    """A Measurement (a scan when ``ids`` is None) with a read-only (m, 2) array of (beta, r) rows."""
    z = read_only(np.array(values, dtype=np.float64).reshape(-1, 2))
    return Measurement(None if ids is None else tuple(ids), z, line, sources=sources)
