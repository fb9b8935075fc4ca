"""A filter in front of another: the state views and the operations handed to the engine behind,
for a layer to override what it changes (``associating.Associating``, ``forgetting.Forgetful``).
Nothing else is forwarded: what only some engines have is found by ``protocol.capability``."""

from __future__ import annotations

from slamviz.core.filters.protocol import Correction, Filter
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Measurement, Motion
from slamviz.core.steps import InitStep, PoseBelief, PredictStep, StateSnapshot, UpdateStep


class Layer:
    """``engine``'s state and operations, unchanged; subclasses override some of them."""

    def __init__(self, engine: Filter) -> None:
        self.engine = engine
        self.config = engine.config
        self.models = engine.models

    @property
    def x(self) -> Vector:
        return self.engine.x

    @property
    def P(self) -> Matrix:
        return self.engine.P

    @property
    def landmark_ids(self) -> tuple[int, ...]:
        return self.engine.landmark_ids

    def slot(self, landmark: int) -> int:
        return self.engine.slot(landmark)

    def variances(self) -> Vector:
        return self.engine.variances()

    def landmark_means(self) -> Matrix:
        return self.engine.landmark_means()

    def landmark_covariances(self) -> Matrix:
        return self.engine.landmark_covariances()

    def pose_belief(self) -> PoseBelief:
        return self.engine.pose_belief()

    def snapshot(self) -> StateSnapshot:
        return self.engine.snapshot()

    def pose_rows(self) -> Matrix:
        return self.engine.pose_rows()

    def covariance_block(self, idx) -> Matrix:
        return self.engine.covariance_block(idx)

    def forget(self, landmarks: tuple[int, ...] | list[int]) -> None:
        self.engine.forget(landmarks)

    def initialise(self, measurement: Measurement) -> InitStep:
        return self.engine.initialise(measurement)

    def predict(self, control: Motion) -> PredictStep:
        return self.engine.predict(control)

    def update(self, measurement: Measurement, on_correction: Correction | None = None) -> UpdateStep:
        return self.engine.update(measurement, on_correction)
