"""A sink beside a student's recorded run: its difference from the reference engine's at each
step, and the reference's own path beside the student's."""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.numerics import Matrix, Vector, wrap
from slamviz.core.steps import State, Step, state_names
from slamviz.sinks.base import Sink
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.heatmap_view import Immediate, log_heatmap
from slamviz.sinks.rerun.world import extent_of


class ReferenceDifference(Sink):
    """At every step: ``compare/position_error`` (the largest |x - x_ref| over the positions,
    the pose's and the landmarks') and ``compare/heading_error`` (|theta - theta_ref|,
    wrapped), P - P_ref as a tensor (``compare/P_difference``, to hover its numbers) and drawn
    (``heatmaps/P_difference``, named and with its colour bar), and the reference's path
    (``world/reference/trajectory``), given the reference's (x, P) after each step."""

    def __init__(self, rec: rr.RecordingStream, reference: list[tuple[Vector, Matrix]], tolerance: float) -> None:
        self.rec, self.reference, self.tolerance = rec, reference, tolerance
        self._drawn: dict[str, object] = {}

    def step(self, index: int, step: Step, state: State, last: bool) -> None:
        x_ref, P_ref = self.reference[index]
        dP = state.P - P_ref
        dx = state.x - x_ref
        self.rec.log("compare/position_error", rr.Scalars(float(np.abs(np.r_[dx[:2], dx[3:]]).max())))
        self.rec.log("compare/heading_error", rr.Scalars(abs(float(wrap(dx[2])))))
        # The grader's tolerance is the scale's least top: a P that follows the reference within it
        # (rounding: 1e-15) is grey, not a checkerboard of noise at full colour.
        tolerance = self.tolerance * (1.0 + float(np.abs(P_ref).max()))
        scale = max(float(np.abs(dP).max()), tolerance)
        self.rec.log("compare/P_difference", rr.Tensor(dP, value_range=(-scale, scale)))
        log_heatmap(Immediate(self.rec.log), "P_difference", dP, state_names(state.landmark_ids), 0,
                    f"P - reference P, step {index} (signed log scale; grey: within {self.tolerance:g})", True,
                    self._drawn, at_least=tolerance)
        if index > 0:
            segment = np.array([self.reference[index - 1][0][:2], x_ref[:2]])
            self.rec.log("world/reference/trajectory", rr.LineStrips2D(segment[None], colors=style.REFERENCE,
                                                                       radii=style.THIN))

    def extent(self) -> Matrix:
        """[[x_min, x_max], [y_min, y_max]] of the reference's poses and landmarks at every step."""
        return extent_of(np.vstack([np.r_[x[:2], x[3:]].reshape(-1, 2) for x, _ in self.reference]))
