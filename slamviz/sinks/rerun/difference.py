"""A sink beside a student's recorded run: its difference from the reference engine's at each step."""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.evaluation import LandmarkErrors
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Dataset
from slamviz.core.steps import Innovation, State, Step


class ReferenceDifference:
    """Logs ``compare/state_error`` (the largest |x - x_ref|) and ``compare/P_difference``
    (P - P_ref) at every step, given the reference's (x, P) after each step."""

    def __init__(self, rec: rr.RecordingStream, reference: list[tuple[Vector, Matrix]]) -> None:
        self.rec, self.reference = rec, reference

    def start(self, dataset: Dataset) -> None:
        pass

    def step(self, index: int, step: Step, state: State, last: bool) -> None:
        x_ref, P_ref = self.reference[index]
        dP = state.P - P_ref
        self.rec.log("compare/state_error", rr.Scalars(float(np.abs(state.x - x_ref).max())))
        scale = max(float(np.abs(dP).max()), 1e-12)
        self.rec.log("compare/P_difference", rr.Tensor(dP, value_range=(-scale, scale)))

    def substep(self, innovations: tuple[Innovation, ...], state: State) -> None:
        pass

    def finish(self, state: State | None, errors: LandmarkErrors | None) -> None:
        pass
