"""The Rerun sink: each step result becomes entities on the ``step`` and ``t`` timelines.

Entity paths are the recording's public interface (docs/recordings.md, "The recording"). The recorder is
a ``slamviz.sinks.Sink``: it reads the state views it is handed and never changes the filter.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.association.decisions import Tally
from slamviz.core.consistency import POSE_DOF, pose_error, pose_nees
from slamviz.core.evaluation import truth_pairs
from slamviz.core.filters import FilterConfig, Forgets, Regional, association_method, capability
from slamviz.core.models import Models
from slamviz.core.numerics import MANY, SAMPLES, SAMPLES_AT_SCALE, Matrix, ellipse_points
from slamviz.core.records import Dataset, Measurement, Truth
from slamviz.core.steps import Innovation, PoseBelief, PredictStep, State, Step, UpdateStep, state_names, state_size
from slamviz.sinks.base import Outcome, Sink
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.association import COLORS, log_association, log_association_metrics, narrate_association
from slamviz.sinks.rerun.columns import Columns
from slamviz.sinks.rerun.documents import description, evaluation, log_line
from slamviz.sinks.rerun.heatmap import correlation, covariance, heatmap, max_abs, pooling
from slamviz.sinks.rerun.heatmap_view import log_heatmap
from slamviz.sinks.rerun.legend import log_legend, play_legend
from slamviz.sinks.rerun.metrics import AXES, dofs_vary, log_nis, log_per_dof, log_series_names
from slamviz.sinks.rerun.narration import correlations_created, jacobians_of, narrate, narrate_correction
from slamviz.sinks.rerun.scale import ScaleView
from slamviz.sinks.rerun.names import extents, place
from slamviz.sinks.rerun.world import HEADING, Seen, error_lines, extent_of, log_grid, log_pending, log_truth_landmarks, span, union

NAMED = 60  # landmarks up to which every one is named at every step
NARRATION_MAX_STATE = 203  # keep the previous P for "new correlations" up to 100 landmarks


class Recorder(Sink):
    """Logs every step of a run to ``rec`` (a file, a live viewer or a stream): a sink.

    ``config`` is the run's (its description and initial pose); ``models`` the filter's, for
    words, rays and dead reckoning."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        models: Models,
        config: FilterConfig,
        *,
        ellipse_sigma: float = 3.0,
        substeps: bool = False,
        prefix: str = "",
        heatmap_every: int = 1,
        ellipses_every: int = 1,
        history_every: int = 1,
        landmark_history_every: int = 1,
    ) -> None:
        self.rec = rec
        self._columns = Columns(rec)  # the small entities' rows, sent as columns
        self._times: dict[str, int] = {}  # the step being logged, on each of its timelines
        self.models = models
        self.config = config
        self.heatmap_every = heatmap_every
        self.ellipses_every = ellipses_every  # landmark ellipses at every N-th update (and step 0, the last)
        self.history_every = history_every  # History's pose ellipses at every N-th step (and the last)
        self.landmark_history_every = landmark_history_every  # History's landmark ellipses: every N-th set (and the last)
        self._ellipse_sets = 0  # sets of landmark ellipses logged so far
        self._span = 1.0  # the world's larger side (m), known at ``start``: marks and names scale with it
        self.tops: dict[str, float] = {}  # each metric's largest value so far (the refit layout's ranges)
        self._bounds = np.array([[-1.0, 1.0], [-1.0, 1.0]])  # the world's bounds at ``start``
        self.seen = Seen()  # where the estimate and the truth were: the world views' final frame
        self._updates = 0
        self.prefix = prefix  # e.g. "runs/sigma_x=0.025/": one run of several in one recording
        self.substeps, self.ellipse_sigma = substeps, ellipse_sigma
        self.truth: Truth | None = None  # the dataset's, known at ``start``
        self._last_xy: np.ndarray | None = None  # the trajectory's end so far
        self._t, self._substep, self._index = 0, 0, 0  # the step being recorded: self._index
        self._updated: set[int] = set()
        self._corrected: list[tuple[int, np.ndarray]] = []  # (landmark, z) corrected so far in the update being logged
        self._labels: tuple[tuple[int, ...], list[str]] = ((), [])  # the last landmark ids and their labels
        self._truth_names = np.empty((0, 4))  # the boxes of the truth's names, which the estimates' keep off
        self._previous_P: Matrix | None = None  # kept for narration while P is small, with its landmarks
        self._previous_ids: tuple[int, ...] = ()  # (correlations are compared only over the same ones)
        self._last_pose: PoseBelief | None = None  # the pose after the last step or substep logged
        self.tally = Tally()  # the associations so far, when the filter decides them
        self._scale = ScaleView()  # the compressed form's region and global updates, forgetting
        self._drawn: dict = {}  # what the heatmaps' seldom-changing parts show (``log_heatmap``)
        self._nis_mapped = False  # whether the updates' dof vary (``dofs_vary``), known at ``start``
        self._at_scale: bool | None = None  # whether the filter is built for scale, known at the first step

    def _scaled(self, state: State) -> bool:
        """Whether the filter is built for scale (the compressed form, forgetting); asked of the first ``state``."""
        if self._at_scale is None:
            self._at_scale = capability(state, Regional) is not None or capability(state, Forgets) is not None
        return self._at_scale

    def log(self, path: str, *args: object, **kwargs: object) -> None:
        """``rec.log`` under this run's prefix (what the helper modules log through)."""
        self.rec.log(self.prefix + path, *args, **kwargs)

    def gather(self, path: str, archetype: type, **fields: object) -> None:
        """A small entity's row at the step being logged (each field a sequence), sent with the next columns."""
        self._columns.add(self.prefix + path, self._times, archetype, **fields)

    def scalar(self, path: str, values: float | np.ndarray | list[float]) -> None:
        """A metric's row at the step being logged."""
        values = np.atleast_1d(np.asarray(values, dtype=np.float64))
        if (finite := values[np.isfinite(values)]).size:
            self.tops[path] = max(self.tops.get(path, -np.inf), float(finite.max()))
        else:
            self.tops.setdefault(path, -np.inf)
        self.gather(path, rr.Scalars, scalars=values)

    @property
    def true_poses(self) -> Matrix | None:
        return None if self.truth is None else self.truth.poses

    # -- the sink ---------------------------------------------------------------------------
    def start(self, dataset: Dataset) -> None:
        """Static context: the y-up world, the description, truth, the dead-reckoned path, and
        the names of the multi-series metrics."""
        self.truth = dataset.truth
        self.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        text = description(dataset, self.config, self.ellipse_sigma)
        self.log("description", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
        self._nis_mapped = dofs_vary(dataset, self.models, self.config)
        log_series_names(self.log, self.true_poses is not None, self.ellipse_sigma, self._nis_mapped)
        path = self.models.dead_reckoning(np.array(self.config.initial_pose), dataset.records)
        self.seen.reckoned = extent_of(path[:, :2])
        self.log(
            "world/robot/dead_reckoning",
            rr.LineStrips2D(path[None, :, :2], colors=style.DEAD_RECKONING, radii=style.THIN),
            static=True,
        )
        from slamviz.sinks.rerun.blueprint import world_bounds

        bounds = world_bounds(dataset, self.config)
        self._bounds, self._span = bounds, span(bounds)
        log_grid(self.log, bounds)
        associated = COLORS if association_method(dataset, self.config) != "known" else None
        pose_truth = self.true_poses is not None
        log_legend(self.log, play_legend(dataset, self.config, self.models))
        if self.truth is None:
            return
        ids = sorted(self.truth.landmarks)
        positions = self.truth.positions(ids)
        self.seen.widen(positions)
        named = pose_truth and len(ids) <= MANY  # a simulation's truth: its own names (a course truth file is in id order)
        letter = "T" if associated else "L"  # without ids the map's L<n> are other landmarks than the truth's
        self._truth_names = log_truth_landmarks(self.log, positions, [f"{letter}{j}" for j in ids] if named else None, bounds)
        if pose_truth:
            self.log(
                "world/robot/truth/trajectory",
                rr.LineStrips2D(self.true_poses[None, :, :2], colors=style.TRUE_POSE, radii=style.THIN),
                static=True,
            )

    def step(self, index: int, step: Step, state: State, last: bool) -> None:
        self.log_step(index, step, state, last)

    def substep(self, innovations: tuple[Innovation, ...], state: State) -> None:
        if self.substeps:
            self.log_substep(innovations, state)

    def finish(self, outcome: Outcome) -> None:
        """Send what is still gathered (a live viewer gets every row logged, even when a run is
        stopped); the evaluation when the run completed with truth."""
        self._columns.flush()
        if (frame := self.seen.frame()) is not None:  # the grid over the estimate too (the start knew the dead reckoning)
            log_grid(self.log, union(self._bounds, frame), frame)  # numbered on the refit views' edges
        if outcome.errors is not None:
            self.log_evaluation(evaluation(outcome.errors))

    # -- logging ---------------------------------------------------------------------------
    def log_substep(self, innovations: tuple[Innovation, ...], state: State) -> None:
        """``Filter.update``'s hook with ``substeps``: one correction as its own tick on the
        ``substep`` timeline only: what the filter holds right after it (the pose and landmark
        ellipses, rays from the pose as corrected so far to the points measured so far, P and the
        correlations while the state is small) and its narration."""
        rec = self.rec
        self._substep += 1
        rec.disable_timeline("step")
        rec.disable_timeline("t")
        rec.set_time("substep", sequence=self._substep)
        self._times = {"substep": self._substep}
        pose = innovations[-1].posterior
        self._log_pose(pose, "updated")
        self._updated.update(inn.landmark for inn in innovations)
        self._log_estimates(state, tuple(inn.landmark for inn in innovations))
        self._log_landmark_ellipses(state)
        self._corrected += [(inn.landmark, inn.z) for inn in innovations]
        ids, z = zip(*self._corrected)
        self._log_rays(pose.mean, Measurement(tuple(ids), np.array(z), 0))
        lines = [narrate_correction(inn, self.models, self._last_pose, jacobians_of(state)) for inn in innovations]
        if (n := state_size(state)) <= NARRATION_MAX_STATE:
            self._log_covariance(state, self._index)
        else:
            lines.append(f"*P and the correlations are drawn per step: a state of {n} entries is too big to draw at every correction.*")
        self._last_pose = pose
        text = f"### Step {self._index}, substep {self._substep}\n\n" + "\n".join(lines)
        self.gather("narration", rr.TextDocument, text=[text], media_type=[rr.MediaType.MARKDOWN])

    def log_step(self, index: int, step: Step, state: State, last: bool = False) -> None:
        """Log step ``index`` (0 = initialisation) once ``state`` holds its result; the heatmaps
        every ``heatmap_every`` steps, the landmark ellipses every ``ellipses_every`` updates,
        both at the ``last``."""
        rec = self.rec
        if isinstance(step, UpdateStep):
            self._t += 1
        if not (isinstance(step, UpdateStep) and step.innovations and self.substeps):
            self._substep += 1  # an update's last correction already took its tick
        self._times = {"step": index, "t": self._t} | ({"substep": self._substep} if self.substeps else {})
        self._corrected = []
        self._in_history = last or index % self.history_every == 0
        for timeline, sequence in self._times.items():
            rec.set_time(timeline, sequence=sequence)
        self._log_robot(step, state)
        self._log_landmarks(step, state, last)
        if last or index % self.heatmap_every == 0:
            self._log_covariance(state, index)
        self._log_metrics(step, state)
        if self.true_poses is not None:
            self._log_consistency(step, self.true_poses[index])
        self.gather("log", rr.TextLog, text=[log_line(index, step)], level=[rr.TextLogLevel.INFO])
        if step.association is not None and step.association.budget_spent:
            text = f"step {index}: JCBB ran out of its node budget (--jcbb-budget); this scan fell back to nearest neighbour"
            self.gather("log", rr.TextLog, text=[text], level=[rr.TextLogLevel.WARN])
        events = self._scale.log(self, index, step, state) if self._scaled(state) else []
        for event in events:
            self.gather("log", rr.TextLog, text=[f"step {index}: {event}"], level=[rr.TextLogLevel.INFO])
        self._log_narration(index, step, state, [e for e in events if not e.startswith("Global update (read)")])
        self._index = index + 1

    def log_evaluation(self, markdown: str) -> None:
        """The per-landmark error table, static, once the run is over."""
        self.log("evaluation", rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)

    # -- one entity family each ------------------------------------------------------------
    def _log_robot(self, step: Step, state: State) -> None:
        pose = step.posterior
        xy, theta = pose.mean[:2], pose.mean[2]
        segment = [xy if self._last_xy is None else self._last_xy, xy]  # O(1) per step; the views show all past ones
        self._last_xy = xy
        self.gather("world/robot/trajectory", rr.LineStrips2D, strips=np.array([segment]), colors=[style.TRAJECTORY],
                    radii=[style.THIN])
        self._log_pose(pose, "predicted" if isinstance(step, PredictStep) else "updated", self._in_history)
        self.seen.widen(xy)
        heading = HEADING * self._span * np.array([np.cos(theta), np.sin(theta)])
        self.gather(
            "world/robot/pose/heading", rr.Arrows2D,
            origins=xy[None], vectors=heading[None], colors=[style.ESTIMATE], radii=[style.ARROW],
        )
        if isinstance(step, UpdateStep):
            self._log_measurements(step)
        if (association := step.association) is not None:
            log_association(self, association, step.prior.mean if isinstance(step, UpdateStep) else pose.mean,
                             state, self.models)

    def _log_pose(self, pose: PoseBelief, kind: str, history: bool = True) -> None:
        """The pose mean and its ellipse, magenta after a predict ("predicted"), blue (drawn over it) otherwise:
        as the current one (``covariance/current``) and, at History's cadence, as History's."""
        xy = pose.mean[:2]
        self.gather("world/robot/pose", rr.Points2D, positions=xy[None], colors=[style.ESTIMATE], radii=[style.POINT])
        color, order = (style.PREDICTED, style.LINE_ORDER) if kind == "predicted" else (style.UPDATED, style.LINE_ORDER + 1)
        ellipse = ellipse_points(xy, pose.cov[:2, :2], self.ellipse_sigma)
        paths = ["world/robot/covariance/current", *([f"world/robot/covariance/{kind}"] if history else [])]
        for path in paths:
            self.gather(path, rr.LineStrips2D, strips=ellipse[None], colors=[color], radii=[style.LINE], draw_order=[order])

    def _log_measurements(self, step: UpdateStep) -> None:
        """Rays from the predicted pose to each measured point: their gap to a landmark is its innovation."""
        times = self._times
        if self.substeps and step.innovations:  # on the substep timeline each correction has its own rays
            self._times = {k: v for k, v in times.items() if k != "substep"}
        self._log_rays(step.prior.mean, step.record)
        self._times = times

    def _log_rays(self, origin: np.ndarray, record: Measurement) -> None:
        """A ray from ``origin`` (a pose) to each point ``record`` measures from it (a range's circle
        or a bearing's ray where one observation fixes no point: ``Models.sightings``)."""
        strips = self.models.sightings(origin, record)
        self.gather("world/measurements", rr.LineStrips2D, strips=strips, colors=[style.RAY], radii=[style.THIN])

    def _log_landmarks(self, step: Step, state: State, last: bool) -> None:
        """The estimates and their names at every update, the ellipses at their cadence. A predict
        moves no landmark and leaves their blocks of P as they were, so what the last update logged
        stands (the names of the landmarks it observed, at scale), except for the ``last`` step's
        ellipses; but the compressed form's predict can end a phase (a global update, a new region)."""
        if isinstance(step, PredictStep):
            if self._scaled(state):
                self._log_estimates(state)
            if last:
                self._log_landmark_ellipses(state, last)
            return
        self._log_estimates(state, tuple(inn.landmark for inn in step.innovations) if isinstance(step, UpdateStep) else ())
        log_pending(self.gather, state, self.models)
        if isinstance(step, UpdateStep):
            self._updated.update(set(step.record.landmark_ids) - set(step.initialised))
            self._updates += 1
            if not last and self._updates % self.ellipses_every:
                return
        self._log_landmark_ellipses(state, last)

    def _log_estimates(self, state: State, observed: tuple[int, ...] = ()) -> None:
        """The landmark means and their names beside their ellipses where they fit (``names.place``;
        past NAMED landmarks, only the ``observed`` ones'; the compressed form's region alone: B's
        are drawn at each global update, ``ScaleView``)."""
        ids, means = self._scale.estimates(state) if self._scaled(state) else (state.landmark_ids, state.landmark_means())
        self.gather("world/landmarks/estimates", rr.Points2D, positions=means, colors=[style.ESTIMATE], radii=[style.POINT])
        labels = self._landmark_labels(ids)
        half = np.zeros_like(means) if self._scaled(state) else extents(state.variances()[3:], self.ellipse_sigma)
        others = None
        if len(ids) > NAMED:  # a big map: the names of the landmarks seen now, not a carpet of them
            seen = np.isin(np.asarray(ids), np.asarray(observed, dtype=np.int64))
            keep = np.flatnonzero(seen)
            others = means[~seen]  # not named, but no name may cover them
            means, labels, half = means[keep], [labels[i] for i in keep], half[keep]
        where, labels = place(means, half, labels, self._span, others=others, taken=self._truth_names)
        self.gather("world/landmarks/names", rr.Points2D, positions=where, labels=labels, radii=[0.0], colors=[style.ESTIMATE],
                    show_labels=[True])

    def _landmark_labels(self, ids: tuple[int, ...]) -> list[str]:
        """"L<id>" for each of ``ids``, made again only when the landmarks change."""
        if self._labels[0] != ids:
            self._labels = ids, [f"L{j}" for j in ids]
        return self._labels[1]

    def _log_landmark_ellipses(self, state: State, last: bool = False) -> None:
        """Every landmark's ellipse, red until its first update, green after (``covariance/current``);
        every ``landmark_history_every``-th set and the ``last`` for History too (``covariance/history``)."""
        colors = style.landmark_colors([j in self._updated for j in state.landmark_ids])
        means = state.landmark_means()
        samples = SAMPLES if len(means) <= MANY else SAMPLES_AT_SCALE
        points = ellipse_points(means, state.landmark_covariances(), self.ellipse_sigma, samples)
        ellipses = rr.LineStrips2D(points, colors=colors, radii=style.LINE)
        history = last or self._ellipse_sets % self.landmark_history_every == 0
        self._ellipse_sets += 1
        for path in ("world/landmarks/covariance/current", *(["world/landmarks/covariance/history"] if history else [])):
            self.log(path, ellipses)
        self.seen.widen(means)
        if self.truth is not None and self.truth.landmarks:
            rows, true_ids = truth_pairs(state, self.truth)
            lines = error_lines(means[rows], self.truth.positions(true_ids)) if rows else np.zeros((0, 2, 2))
            self.log("world/landmarks/errors", rr.LineStrips2D(lines, colors=style.TRUTH_ERROR, radii=style.THIN))

    def _log_narration(self, index: int, step: Step, state: State, events: list[str]) -> None:
        small = state_size(state) <= NARRATION_MAX_STATE
        P = state.P if small else None
        created = []
        ids = state.landmark_ids
        if small and isinstance(step, UpdateStep) and step.innovations and self._previous_ids == ids:
            kept = {inn.landmark for inn in step.innovations} & set(ids)  # forgetting may have removed some
            observed = {i for j in kept for i in (state.slot(j), state.slot(j) + 1)}
            created = correlations_created(self._previous_P, P, state_names(ids), observed | {0, 1, 2})
        text = narrate(index, step, self.models, created, jacobians_of(state))
        if (association := step.association) is not None:
            text += "\n" + narrate_association(association) + "\n"
        if events:
            text += "\n" + "\n\n".join(events) + "\n"
        self.gather("narration", rr.TextDocument, text=[text], media_type=[rr.MediaType.MARKDOWN])
        self._last_pose = step.posterior
        self._previous_P, self._previous_ids = P, ids

    def _log_covariance(self, state: State, index: int) -> None:
        """P and its correlations, pooled to at most 512 x 512 (max-abs) for big maps, which are
        worked on in float32 (``heatmap.covariance``; what is logged is float16 or float32): as
        tensors (the numbers) and drawn with their states' names and colour bars (``heatmap_view``)."""
        P = covariance(state)
        scale = max_abs(P)
        b = pooling(len(P))
        names = state_names(state.landmark_ids)
        pooled_P = heatmap(P, b)  # pooled (a new array) when b > 0: P, a copy of ours then, becomes rho in place
        pooled_rho = heatmap(correlation(P, out=P if b > 0 else None), b)
        self.log("covariance/P", rr.Tensor(pooled_P, value_range=(-scale, scale)))
        self.log("covariance/correlation", rr.Tensor(pooled_rho, value_range=(-1.0, 1.0)))
        log_heatmap(self, "P", pooled_P, names, b, f"P, step {index} (signed log scale)", True, self._drawn)
        log_heatmap(self, "correlation", pooled_rho, names, b, f"correlation, step {index}", False, self._drawn)

    def _log_metrics(self, step: Step, state: State) -> None:
        variances = state.variances()
        self.scalar("metrics/pose_sigma", np.sqrt(variances[:2]))
        self.scalar("metrics/pose_sigma_theta", np.degrees(np.sqrt(variances[2])))
        total = variances[3:].sum()
        self.scalar("metrics/landmark_variance", np.log10(total) if total > 0 else np.nan)
        if isinstance(step, UpdateStep) and step.dof:
            log_nis(self.scalar, step.nis, step.dof, self._nis_mapped)
        if (association := step.association) is not None:
            self.tally.add(association)
            log_association_metrics(self, association, self.tally)

    def _log_consistency(self, step: Step, true_pose: np.ndarray) -> None:
        """Pose NEES per dof with its 3-dof band, and each axis's error with its +-n sigma bounds
        (theta's in degrees)."""
        belief = step.posterior
        log_per_dof(self.scalar, "metrics/nees", pose_nees(belief, true_pose) / POSE_DOF, POSE_DOF)
        bound = self.ellipse_sigma * np.sqrt(np.diagonal(belief.cov))
        self.gather("world/robot/truth/pose", rr.Points2D, positions=true_pose[None, :2], colors=[style.TRUE_POSE], radii=[style.POINT])
        for axis, e, b in zip(AXES, pose_error(belief, true_pose), bound):
            e, b = (np.degrees(e), np.degrees(b)) if axis == "theta" else (e, b)
            self.scalar(f"metrics/error/{axis}", [e, b, -b])
