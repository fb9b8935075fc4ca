"""The smoother beside the EKF in play's recording (``play --smoother isam2``): at every step
the smoother takes the same record (``studies.smoother``) and its newest pose is logged with its
marginal ellipse, its sigmas beside the EKF's and the EKF's distance from it; every ``every``
steps (and at the last) its whole trajectory, map and landmark marginals, whose cost grows with
the map. After the last step, one Gauss-Newton over the whole graph: the batch optimum."""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.numerics import MANY, SAMPLES, SAMPLES_AT_SCALE, ellipse_points
from slamviz.core.records import Dataset
from slamviz.core.steps import State, Step, UpdateStep
from slamviz.sinks.base import Outcome, Sink
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.columns import Columns
from slamviz.sinks.rerun.legend import log_legend
from slamviz.studies.smoother import SmoothedMap, Smoother

#: Whole-map logs per run at most: the smoother's trajectory and map every N steps, N = steps / this
#: (each costs a full back-substitution and a marginal per landmark: Victoria Park's last, 0.1 s).
MAP_LOGS = 100
#: Landmark marginals per run at most, over all the whole-map logs (about 0.5 ms each at 150 landmarks).
MARGINALS = 20_000


def default_every(steps: int, landmarks: int) -> int:
    """The smoother's whole-map cadence: every step up to ``MAP_LOGS`` steps, else about
    ``MAP_LOGS`` times per run, and fewer where the map's marginals would pass ``MARGINALS``
    (Victoria Park's 10 300 steps and 151 landmarks: every 103rd; 2000 landmarks over 800 steps:
    every 80th)."""
    return max(1, -(-steps // MAP_LOGS), -(-steps * landmarks // MARGINALS))


def merged(*tops: dict[str, float]) -> dict[str, float]:
    """Each metric's largest value over several sinks' ``tops``."""
    out: dict[str, float] = {}
    for each in tops:
        for path, top in each.items():
            out[path] = max(out.get(path, top), top)
    return out


def map_rms(state: State, landmarks: dict[int, np.ndarray]) -> float:
    """sqrt(mean_j |l_j - s_j|^2) over the landmarks in both the EKF's map and ``landmarks``
    (the smoother's); NaN when there is none."""
    ekf = dict(zip(state.landmark_ids, state.landmark_means()))
    common = [j for j in landmarks if j in ekf]
    if not common:
        return float("nan")
    return float(np.sqrt(np.mean([np.sum((ekf[j] - landmarks[j]) ** 2) for j in common])))


class SmootherView(Sink):
    """Logs ``smoother``'s estimate beside the recorder's at each step (``world/smoother/*``,
    ``metrics/pose_sigma/smoother``, ``metrics/pose_sigma_theta/smoother``, ``metrics/smoother/*``)."""

    def __init__(self, rec: rr.RecordingStream, smoother: Smoother, every: int, ellipse_sigma: float,
                 legend: list[tuple]) -> None:
        self.rec, self.smoother, self.every, self.ellipse_sigma = rec, smoother, every, ellipse_sigma
        self.legend = legend  # logged over the recorder's: its entries and the smoother's
        self.records: tuple = ()
        self._columns = Columns(rec)  # the per-step rows, sent as columns
        self._times: dict[str, int] = {}  # the step being logged on the recorder's timelines (play refuses substeps)
        self._t = 0
        self.tops: dict[str, float] = {}  # each sigma's largest value (the refit layout's ranges)
        self.final: SmoothedMap | None = None  # after the last step's Gauss-Newton
        self.iterations, self.converged = 0, False

    def start(self, dataset: Dataset) -> None:
        self.records = (dataset.first, *dataset.records)
        self._samples = SAMPLES if dataset.k <= MANY else SAMPLES_AT_SCALE
        log = self.rec.log
        log_legend(log, self.legend)
        log("metrics/pose_sigma/smoother", rr.SeriesLines(names=["smoother sigma x (m)", "smoother sigma y (m)"],
                                                           colors=[style.SMOOTHER, style.SMOOTHER_DARK]), static=True)
        log("metrics/pose_sigma_theta/smoother", rr.SeriesLines(names=["smoother sigma theta (deg)"], colors=[style.SMOOTHER]),
            static=True)
        log("metrics/smoother/pose", rr.SeriesLines(names=["EKF pose - smoother pose (m)"], colors=[style.ESTIMATE]), static=True)
        log("metrics/smoother/landmarks", rr.SeriesLines(names=["EKF landmarks - smoother's, RMS (m)"], colors=[style.SMOOTHER]),
            static=True)

    def step(self, index: int, step: Step, state: State, last: bool) -> None:
        self.smoother.add(self.records[index])
        self._t += isinstance(step, UpdateStep)
        self._times = {"step": index, "t": self._t}
        belief = self.smoother.pose()
        sigmas = np.sqrt(np.diagonal(belief.cov))
        self._scalar("metrics/pose_sigma/smoother", sigmas[:2])
        self._scalar("metrics/pose_sigma_theta/smoother", [np.degrees(sigmas[2])])
        self._gather("world/smoother/pose", rr.Points2D, positions=belief.mean[None, :2], colors=[style.SMOOTHER],
                     radii=[style.POINT])
        ellipse = ellipse_points(belief.mean[:2], belief.cov[:2, :2], self.ellipse_sigma)
        self._gather("world/smoother/covariance/pose", rr.LineStrips2D, strips=[ellipse], colors=[style.SMOOTHER],
                     radii=[style.THIN])
        self._gather("metrics/smoother/pose", rr.Scalars, scalars=[float(np.hypot(*(state.x[:2] - belief.mean[:2])))])
        if last or index % self.every == 0:
            self._log_map(self.smoother.estimate(marginals=True), state)

    def finish(self, outcome: Outcome) -> None:
        """After a completed run: the Gauss-Newton to the optimum, logged at the last step."""
        self._columns.flush()
        if outcome.completed and outcome.state is not None:
            self.final, self.iterations, self.converged = self.smoother.relinearise()
            self._log_final_pose(self.final, outcome.state)
            self._log_map(self.final, outcome.state)

    def summary(self, state: State) -> str:
        """One line: how the smoother ended and how far the EKF ended from it."""
        if self.final is None:
            return "slamviz: the smoother stopped with the run"
        if not self.converged:
            return (f"slamviz: the smoother's final solve did not converge ({self.iterations} Levenberg-Marquardt "
                    "iterations): its last map is not the batch optimum; 'slamviz compare' solves it from the EKF's estimate")
        pose = float(np.hypot(*(state.x[:2] - self.final.poses[-1, :2])))
        rms = map_rms(state, self.final.landmarks)
        ends = f"the EKF ends {pose:.3f} m from its last pose" + ("" if np.isnan(rms) else f", landmarks RMS {rms:.3f} m from its map")
        return (f"slamviz: smoother (ISAM2) relinearised to the batch optimum in {self.iterations} Levenberg-Marquardt "
                f"iteration{'s' if self.iterations != 1 else ''}; {ends}")

    def _log_final_pose(self, final: SmoothedMap, state: State) -> None:
        """The last step's pose, ellipse and distance again, at the optimum."""
        log, mean = self.rec.log, final.poses[-1]
        log("world/smoother/pose", rr.Points2D(mean[None, :2], colors=style.SMOOTHER, radii=style.POINT))
        log("world/smoother/covariance/pose", rr.LineStrips2D(
            [ellipse_points(mean[:2], final.pose_cov[:2, :2], self.ellipse_sigma)], colors=style.SMOOTHER, radii=style.THIN))
        log("metrics/smoother/pose", rr.Scalars([float(np.hypot(*(state.x[:2] - mean[:2])))]))

    def _log_map(self, smoothed: SmoothedMap, state: State) -> None:
        """The smoother's whole trajectory, landmarks and their ellipses, and the EKF's map's distance."""
        log = self.rec.log  # at the recorder's time of this step
        log("world/smoother/trajectory", rr.LineStrips2D([smoothed.poses[:, :2]], colors=style.SMOOTHER, radii=style.THIN))
        ids = sorted(smoothed.landmarks)
        if not ids:
            return
        means = np.array([smoothed.landmarks[j] for j in ids])
        covariances = np.array([smoothed.covariances[j] for j in ids])
        log("world/smoother/landmarks", rr.Points2D(means, colors=style.SMOOTHER, radii=style.POINT))
        log("world/smoother/covariance/landmarks", rr.LineStrips2D(
            ellipse_points(means, covariances, self.ellipse_sigma, self._samples), colors=style.SMOOTHER_ELLIPSE,
            radii=style.THIN))
        log("metrics/smoother/landmarks", rr.Scalars([map_rms(state, smoothed.landmarks)]))

    def _gather(self, path: str, archetype: type, **fields) -> None:
        """A row of ``path`` at the step being logged, sent with the next columns."""
        self._columns.add(path, self._times, archetype, **fields)

    def _scalar(self, path: str, values) -> None:
        """A sigma's row, its largest value kept under the EKF's metric's name (their plot's range)."""
        shared = path.removesuffix("/smoother")
        self.tops[shared] = max(self.tops.get(shared, 0.0), *values)
        self._gather(path, rr.Scalars, scalars=values)

