"""The Rerun sink: each step result becomes entities on the ``step`` and ``t`` timelines.

Entity paths are the recording's public interface (README, "The recording"). The recorder
reads the engine's read-only views while it handles a step and never changes the filter.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.ellipse import ellipse_points
from slamviz.engine import EkfSlam
from slamviz.evaluation import LandmarkErrors
from slamviz.models import Matrix, inverse_measure
from slamviz.recorder import documents, style
from slamviz.steps import InitStep, PredictStep, Step, UpdateStep

HEADING_LENGTH = 1.0  # metres
POSE_SIGMA_NAMES = ["sigma x (m)", "sigma y (m)", "sigma theta (rad)"]


class Recorder:
    """Logs every step of a run to ``rec`` (a file, a live viewer or a stream)."""

    def __init__(self, rec: rr.RecordingStream, *, ellipse_sigma: float = 3.0) -> None:
        self.rec = rec
        self.ellipse_sigma = ellipse_sigma
        self._path: list[np.ndarray] = []
        self._t = 0
        self._updated: set[int] = set()

    def log_setup(self, description: str, truth: Matrix | None) -> None:
        """Static context: the y-up world, the description document and ground truth."""
        rec = self.rec
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log("description", rr.TextDocument(description, media_type=rr.MediaType.MARKDOWN), static=True)
        rec.log("metrics/pose_sigma", rr.SeriesLines(names=POSE_SIGMA_NAMES), static=True)
        if truth is not None:
            rec.log(
                "world/landmarks/truth",
                rr.Points2D(truth, colors=style.TRUTH, radii=style.TRUTH_POINT),
                static=True,
            )

    def log_step(self, index: int, step: Step, engine: EkfSlam) -> None:
        """Log step ``index`` (0 = initialisation) after the engine has applied it."""
        rec = self.rec
        if isinstance(step, UpdateStep):
            self._t += 1
        rec.set_time("step", sequence=index)
        rec.set_time("t", sequence=self._t)
        self._log_robot(step)
        self._log_landmarks(step, engine)
        self._log_covariance(engine.P)
        self._log_metrics(step, engine)
        rec.log("log", rr.TextLog(documents.log_line(index, step), level=rr.TextLogLevel.INFO))

    def log_evaluation(self, errors: LandmarkErrors) -> None:
        """The per-landmark error table, static, once the run is over."""
        self.rec.log(
            "evaluation",
            rr.TextDocument(documents.evaluation(errors), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )

    # -- one entity family each ------------------------------------------------------------
    def _log_robot(self, step: Step) -> None:
        rec = self.rec
        pose = step.pose if isinstance(step, InitStep) else step.posterior
        xy, theta = pose.mean[:2], pose.mean[2]
        self._path.append(xy)
        rec.log(
            "world/robot/trajectory",
            rr.LineStrips2D(np.array(self._path)[None], colors=style.TRAJECTORY, radii=style.THIN),
        )
        rec.log("world/robot/pose", rr.Points2D([xy], colors=style.ESTIMATE, radii=style.POINT))
        rec.log(
            "world/robot/pose/heading",
            rr.Arrows2D(
                origins=[xy],
                vectors=[HEADING_LENGTH * np.array([np.cos(theta), np.sin(theta)])],
                colors=style.HEADING,
                radii=style.THIN,
            ),
        )
        kind, color = (
            ("predicted", style.PREDICTED) if isinstance(step, PredictStep) else ("updated", style.UPDATED)
        )
        ellipse = ellipse_points(xy, pose.cov[:2, :2], self.ellipse_sigma)
        rec.log(
            f"world/robot/covariance/{kind}",
            rr.LineStrips2D(ellipse[None], colors=color, radii=style.LINE),
        )
        if isinstance(step, UpdateStep):
            self._log_measurements(step)

    def _log_measurements(self, step: UpdateStep) -> None:
        """Rays from the predicted pose to each measured point: their gap to a landmark is its innovation."""
        origin = step.prior.mean
        rays = [
            np.array([origin[:2], inverse_measure(origin, inn.z)]) for inn in step.innovations
        ]
        self.rec.log("world/measurements", rr.LineStrips2D(rays, colors=style.RAY, radii=style.THIN))

    def _log_landmarks(self, step: Step, engine: EkfSlam) -> None:
        rec = self.rec
        ids = engine.landmark_ids
        means = engine.landmark_means()
        labels = [f"L{j}" for j in ids]
        rec.log(
            "world/landmarks/estimates",
            rr.Points2D(means, colors=style.ESTIMATE, radii=style.POINT, labels=labels),
        )
        if isinstance(step, PredictStep):
            return  # predict leaves every landmark's block as it was
        if isinstance(step, UpdateStep):
            self._updated.update(inn.landmark for inn in step.innovations)
        colors = [
            style.UPDATED_LANDMARK if j in self._updated else style.NEW_LANDMARK for j in ids
        ]
        ellipses = ellipse_points(means, engine.landmark_covariances(), self.ellipse_sigma)
        rec.log(
            "world/landmarks/covariance",
            rr.LineStrips2D(ellipses, colors=colors, radii=style.LINE),
        )

    def _log_covariance(self, P: Matrix) -> None:
        rec = self.rec
        scale = float(np.abs(P).max())
        rec.log("covariance/P", rr.Tensor(P, value_range=(-scale, scale)))
        sigma = np.sqrt(np.diagonal(P))
        correlation = P / np.outer(sigma, sigma)
        rec.log(
            "covariance/correlation",
            rr.Tensor(correlation, value_range=(-1.0, 1.0)),
        )

    def _log_metrics(self, step: Step, engine: EkfSlam) -> None:
        rec = self.rec
        rec.log("metrics/pose_sigma", rr.Scalars(np.sqrt(np.diagonal(engine.P)[:3])))
        landmark_variance = float(np.trace(engine.P[3:, 3:]))
        rec.log("metrics/landmark_variance", rr.Scalars(landmark_variance))
        if isinstance(step, UpdateStep):
            rec.log("metrics/nis", rr.Scalars(step.nis))
