"""Trajectories for evo: the estimated, true and dead-reckoned poses as TUM files.

One line per pose, ``t x y z qx qy qz qw`` (the TUM RGB-D benchmark's format, read by
``evo_ape tum``): t is the step index (0 = the initialisation from the first measurement, +1 per
record: the recording's ``step`` timeline; no data format slamviz reads has a clock), x and y in
metres, z = 0, and the heading theta as the unit quaternion about z with the scalar last,
(0, 0, sin(theta/2), cos(theta/2)), theta wrapped into [-pi, pi) first so that qw >= 0.

The poses are taken after the initialisation and after each update (the course's t), or after
every step with ``every_step``; ``truth.tum`` (where the data know the true poses) and
``dead_reckoning.tum`` hold the same instants as ``estimate.tum``, so evo pairs them one to one.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np

from slamviz.core.models import Models
from slamviz.core.numerics import Matrix, Pose, Vector, wrap
from slamviz.core.records import Dataset, Measurement
from slamviz.core.steps import PredictStep, State, Step
from slamviz.sinks.atomic import cannot_write, write_texts_atomic
from slamviz.sinks.base import Sink

ESTIMATE, TRUTH, DEAD_RECKONING = "estimate.tum", "truth.tum", "dead_reckoning.tum"


def quaternions(theta: Vector) -> Matrix:
    """(qx, qy, qz, qw) = (0, 0, sin(theta/2), cos(theta/2)) per heading, (n, 4), theta wrapped."""
    half = wrap(np.asarray(theta, dtype=np.float64)) / 2
    return np.stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)], axis=-1)


def tum_text(what: str, steps: list[int], poses: Matrix) -> str:
    """The TUM lines of ``poses`` (n, 3) at ``steps``, full float precision, after one comment line."""
    rows = np.column_stack([poses[:, 0], poses[:, 1], np.zeros(len(poses)), quaternions(poses[:, 2])])
    lines = [f"# slamviz {what}: t (the step index) x y z qx qy qz qw"]
    lines += [f"{t} " + " ".join(repr(float(v)) for v in row) for t, row in zip(steps, rows)]
    return "\n".join(lines) + "\n"


def check_folder(folder: str | os.PathLike[str]) -> Path:
    """``folder`` as a path, if it is a folder or can be made one; a one-line error otherwise
    (before any work is done)."""
    path = Path(folder)
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        raise cannot_write(folder, os.strerror(errno.ENOTDIR))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise cannot_write(folder, os.strerror(errno.EACCES))
    return path


class TumTrajectories(Sink):
    """A sink gathering the three trajectories of a run; ``write`` puts them in ``folder``
    atomically (all files or none) once the run is over."""

    def __init__(self, folder: str | os.PathLike[str], models: Models, initial_pose: Pose, every_step: bool = False) -> None:
        self.folder = Path(folder)
        self.models = models
        self.initial_pose = np.asarray(initial_pose, dtype=np.float64)
        self.every_step = every_step

    def start(self, dataset: Dataset) -> None:
        # The dead-reckoned pose at step i: after the controls among the first i records.
        controls = np.cumsum([0, *(not isinstance(r, Measurement) for r in dataset.records)])
        self.dead_reckoning = self.models.dead_reckoning(self.initial_pose, dataset.records)[controls]
        self.truth = dataset.truth.poses if dataset.truth is not None else None
        self.steps: list[int] = []
        self.estimates: list[Pose] = []

    def step(self, index: int, step: Step, state: State | None, last: bool) -> None:
        if self.every_step or not isinstance(step, PredictStep):
            self.steps.append(index)
            self.estimates.append(step.posterior.mean)

    def texts(self) -> dict[Path, str]:
        """Each file's path and text: estimate.tum, truth.tum (if the true poses are known) and
        dead_reckoning.tum."""
        texts = {self.folder / ESTIMATE: tum_text("estimate", self.steps, np.array(self.estimates).reshape(-1, 3))}
        if self.truth is not None:
            texts[self.folder / TRUTH] = tum_text("truth", self.steps, self.truth[self.steps])
        texts[self.folder / DEAD_RECKONING] = tum_text("dead reckoning", self.steps, self.dead_reckoning[self.steps])
        return texts

    def write(self) -> list[Path]:
        """Write the files, all of them or none; returns their paths."""
        texts = self.texts()
        write_texts_atomic(texts)
        return list(texts)
