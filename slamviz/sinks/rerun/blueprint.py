"""The default layout stored in every recording: history and current world views, P, metrics, text."""

from __future__ import annotations

import functools

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.filters import FilterConfig, association_method
from slamviz.core.models import models_for
from slamviz.core.models.sigmas import Sigmas
from slamviz.core.numerics import Matrix
from slamviz.core.records import Dataset, Measurement
from slamviz.sinks.rerun.association import NOW
from slamviz.sinks.rerun.heatmap_view import SIDE
from slamviz.sinks.rerun.metrics import CONSISTENCY_TOP, MAPPED_NIS_VIEW, dofs_vary
from slamviz.sinks.rerun.world import bounds_of


def all_past(timeline: str) -> rrb.VisibleTimeRange:
    """Every step of ``timeline`` up to the cursor."""
    return rrb.VisibleTimeRange(
        timeline, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative(seq=0)
    )


TIMELINES = ("step", "t", "substep")


# The time ranges are made when the first layout is, once (not at import: the CLI's first
# conversion of a list to Arrow is asked with pandas hidden, ``cli._pyarrow_without_pandas``).
@functools.cache
def path_so_far() -> rrb.VisibleTimeRanges:
    """The trajectory is logged a segment per step: the path so far is every segment up to the
    cursor, on whichever timeline the user scrubs."""
    return rrb.VisibleTimeRanges([all_past(timeline) for timeline in TIMELINES])


@functools.cache
def now_only() -> rrb.VisibleTimeRanges:
    """The cursor's step only, on every timeline."""
    return rrb.VisibleTimeRanges([
        rrb.VisibleTimeRange(
            timeline,
            start=rrb.TimeRangeBoundary.cursor_relative(seq=0),
            end=rrb.TimeRangeBoundary.cursor_relative(seq=0),
        )
        for timeline in TIMELINES
    ])
DIVERGING = rr.components.Colormap.CyanToYellow


def last_of_every(every: int) -> rrb.VisibleTimeRanges:
    """The last ``every`` steps up to the cursor: what was logged once every ``every`` steps shows
    once (History's view of the smoother's path and map, which it would otherwise pile up)."""
    return rrb.VisibleTimeRanges([
        rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.cursor_relative(seq=1 - every),
                             end=rrb.TimeRangeBoundary.cursor_relative(seq=0))
        for timeline in TIMELINES
    ])


def sightings(dataset: Dataset, sigmas: Sigmas, initial_pose: tuple[float, float, float]):
    """(dead-reckoned position (2,), the points it sees (k, 2)) for each measurement, and each
    pose of the dead-reckoned path from ``initial_pose`` with no points: what the views must hold,
    before the run."""
    models = models_for(dataset, sigmas)
    pose = np.array(initial_pose, dtype=np.float64)
    yield pose[:2], np.zeros((0, 2))
    for record in (dataset.first, *dataset.records):
        if isinstance(record, Measurement):
            yield pose[:2], models.points(pose, record)
        else:
            pose = models.motion.move(pose, record)[0]
            yield pose[:2], np.zeros((0, 2))


def world_bounds(dataset: Dataset, config: FilterConfig) -> Matrix:
    """[[x_min, x_max], [y_min, y_max]] covering the dead-reckoned path, every measured point
    seen from it and the dataset's truth, with a margin: known before the filter runs. The layout
    and the recorder both ask, so the last two answers are kept (a pass over every record: 65 ms
    for the 5000-tree city), by what they depend on (a config's own fields need not hash: an
    initial pose given as an array)."""
    return _world_bounds(dataset, config.sigmas, tuple(map(float, config.initial_pose))).copy()


@functools.lru_cache(maxsize=2)
def _world_bounds(dataset: Dataset, sigmas: Sigmas, initial_pose: tuple[float, float, float]) -> Matrix:
    truth = dataset.truth
    points = [np.vstack([position[None], seen]) for position, seen in sightings(dataset, sigmas, initial_pose)]
    if truth is not None:
        points.append(truth.positions(sorted(truth.landmarks)))
        if truth.poses is not None:
            points.append(truth.poses[:, :2])
    return bounds_of(np.vstack(points))


def scan_reach(dataset: Dataset, config: FilterConfig) -> float:
    """The Scan view's half-width: the farthest return from the robot in the data, plus a quarter."""
    far = max((float(np.max(np.linalg.norm(seen - position, axis=1), initial=0.0))
               for position, seen in sightings(dataset, config.sigmas, config.initial_pose)), default=0.0)
    return 1.25 * far if np.isfinite(far) and far > 0 else 10.0


def play_blueprint(
    dataset: Dataset, config: FilterConfig, comparison: bool = False, bounds: Matrix | None = None,
    tops: dict[str, float] | None = None, smoother_every: int | None = None, watching: bool = False,
    compact: bool = False,
) -> rrb.Blueprint:
    """``play``'s layout for ``dataset``: bounded by ``bounds`` (default ``world_bounds``), with the
    NEES and pose-error plots where true poses are known, or (``comparison``) a student's
    difference from the reference; ``tops``: each metric's largest value, known at the end of a
    run, from which the sigma plots' axes run (from 0); ``smoother_every``: with the smoother's
    views (``play --smoother``, its map logged every so many steps); ``watching``: a try of
    ``play --watch``, its "This try" panel first among the documents; ``compact``: for a notebook
    cell's width (``slamviz.explore``)."""
    poses = dataset.truth is not None and dataset.truth.poses is not None
    reach = scan_reach(dataset, config) if association_method(dataset, config) != "known" else None
    return default_blueprint(
        world_bounds(dataset, config) if bounds is None else bounds, pose_truth=poses and not comparison, comparison=comparison, scan=reach,
        scale=config.at_scale, tops=tops, smoother_every=smoother_every, watching=watching, compact=compact,
        nis_mapped=dofs_vary(dataset, models_for(dataset, config.sigmas), config),
    )


def default_blueprint(
    bounds: Matrix, pose_truth: bool = False, comparison: bool = False, scan: float | None = None, scale: bool = False,
    tops: dict[str, float] | None = None, smoother_every: int | None = None, watching: bool = False,
    compact: bool = False, nis_mapped: bool = False,
) -> rrb.Blueprint:
    """The layout: the world twice (all past steps / the current step), P, metrics, documents;
    with ``pose_truth`` also the NEES and the per-axis errors; with ``comparison`` a student's
    difference from the reference (P difference heatmap, largest state error); with ``scan`` (the
    association's runs: a half-width in metres) the Scan view, a window that follows the robot, in
    front of the current step's, and the association's metrics (returns, pairs and gates show at each update);
    with ``scale`` the state's size, each step's and each global update's cost; with
    ``smoother_every`` the EKF's distance from the smoother first and the smoother's sigmas named;
    ``watching``: with a "This try" panel first among the documents; ``compact``: the world views above,
    the metrics, heatmaps, and the legend and documents in a row below (a notebook cell is 800 to 1000 px wide);
    ``nis_mapped``: the run's NIS is drawn at 2 dof, its view named so (``metrics.dofs_vary``)."""
    visual_bounds = y_up_bounds(bounds)
    history = history_view("History (all past steps)", "", visual_bounds, smoother_every)
    current = current_view("Current step", "/", visual_bounds)
    if scan is not None:
        current = rrb.Tabs(current_view("Scan (around the robot)", "/world/scan",
                                        rrb.VisualBounds2D(x_range=[-scan, scan], y_range=[-scan, scan]), SCAN_LEAVES),
                           current)
    tensors = [heatmap_view("P", "/heatmaps/P"), heatmap_view("Correlation", "/heatmaps/correlation")]
    tensors.append(rrb.TensorView(
        name="P (values)",
        origin="/covariance/P",
        scalar_mapping=rrb.TensorScalarMapping(colormap=DIVERGING),
        view_fit="FillKeepAspectRatio",
    ))
    if comparison:
        tensors.insert(0, heatmap_view("P - reference P", "/heatmaps/P_difference"))
        tensors.append(rrb.TensorView(
            name="P - reference P (values)",
            origin="/compare/P_difference",
            scalar_mapping=rrb.TensorScalarMapping(colormap=DIVERGING),
            view_fit="FillKeepAspectRatio",
        ))
    heatmaps = rrb.Tabs(*tensors)
    smoothed = "" if smoother_every is None else "; smoother: x chartreuse, y olive"
    series = [
        plot(f"Pose sigma (m): x red, y blue{smoothed}", "/metrics/pose_sigma", from_zero(tops, "metrics/pose_sigma")),
        plot("Heading sigma (deg)" + ("" if smoother_every is None else ": EKF cyan, smoother chartreuse"),
             "/metrics/pose_sigma_theta", from_zero(tops, "metrics/pose_sigma_theta")),
        plot(MAPPED_NIS_VIEW if nis_mapped else "NIS per dof, 95% band grey", "/metrics/nis", CONSISTENCY_RANGE),
        plot("log10 total landmark variance (m^2)", "/metrics/landmark_variance"),
    ]
    if pose_truth:
        errors = [plot(f"error {a} ({u}), +-sigma bounds grey", f"/metrics/error/{a}") for a, u in zip("xy", "mm")]
        errors.append(plot("error theta (deg), +-sigma bounds grey", "/metrics/error/theta"))
        series[2:2] = [
            plot("Pose NEES per dof, 95% band grey", "/metrics/nees", CONSISTENCY_RANGE),
            rrb.Horizontal(*errors, name="Pose errors"),
        ]
    if comparison:
        series[0:0] = [
            plot("State error vs reference, positions (m)", "/compare/position_error"),
            plot("State error vs reference, heading (rad)", "/compare/heading_error"),
        ]
    if smoother_every is not None:
        cadence = "each step" if smoother_every == 1 else f"every {smoother_every} steps"
        series.insert(0, plot(f"EKF - smoother (m): pose white, each step; landmarks RMS chartreuse, {cadence}",
                              "/metrics/smoother"))
    if scale:
        parts = {"state_size": "state size", "step_ms": "filter ms per step", "global_update_s": "global updates (s)"}
        views = [plot(name, f"/metrics/scale/{path}") for path, name in parts.items()]
        series.insert(0, rrb.Horizontal(*views, name="Scale"))
    if scan is not None:
        parts = {"per_scan": "per scan", "so_far": "precision, recall", "map": "map vs truth", "jcbb_nodes": "JCBB nodes"}
        views = [rrb.TimeSeriesView(name=name, origin=f"/metrics/association/{path}") for path, name in parts.items()]
        series.insert(0, rrb.Horizontal(*views, name="Association"))
    metrics = rrb.Tabs(*series)
    texts = [
        *([try_view()] if watching else []),
        rrb.TextDocumentView(name="Narration", origin="/narration"),
        rrb.TextDocumentView(name="Evaluation", origin="/evaluation"),
        rrb.TextDocumentView(name="About", origin="/description"),
        rrb.TextLogView(name="Log", origin="/log"),
    ]
    if compact:  # the legend, the first of the texts' tabs: a fourth column would clip it
        below = rrb.Horizontal(metrics, heatmaps, rrb.Tabs(legend_view(), *texts), column_shares=[1.3, 1, 1.1])
        return rrb.Blueprint(rrb.Vertical(rrb.Horizontal(history, current), below, row_shares=[3, 2.2]), *panels())
    documents = rrb.Tabs(*texts)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Horizontal(history, current, legend_view(), column_shares=[1, 1, 0.42]), metrics, row_shares=[3, 1]),
            rrb.Vertical(heatmaps, documents, row_shares=[1, 1]),
            column_shares=[3, 1.2],
        ),
        *panels(),
    )


#: NIS and NEES per degree of freedom: their 95% bands sit in [0, 4] from a few dof on; a value
#: above is marked at the top edge (``metrics.beyond``; the numbers are in the log and the narration).
CONSISTENCY_RANGE = (0.0, CONSISTENCY_TOP)


def from_zero(tops: dict[str, float] | None, path: str) -> tuple[float, float] | None:
    """A sigma's axis: from 0 (a sigma is never below it, and autoscaling from its smallest value
    makes a steady sigma look wild) to a little above its largest value; None until that is known."""
    top = (tops or {}).get(path)
    return (0.0, 1.08 * top) if top is not None and 0 < top < float("inf") else None


def plot(name: str, origin: str, y_range: tuple[float, float] | None = None) -> rrb.TimeSeriesView:
    """A metric's plot: its colours named in ``name`` (no legend over the data), the step axis
    from step 0 to the cursor in every plot so that they line up (NIS has no value before the
    first update, NEES has one at step 0)."""
    return rrb.TimeSeriesView(
        name=name, origin=origin, plot_legend=rrb.PlotLegend(visible=False),
        axis_x=rrb.TimeAxis(view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seq=0), end=rrb.TimeRangeBoundary.cursor_relative(seq=0)
        )),
        **({"axis_y": rrb.ScalarAxis(range=y_range)} if y_range else {}),
    )


def heatmap_view(name: str, origin: str) -> rrb.Spatial2DView:
    """A drawn heatmap (``heatmap_view``): its cells, names, block lines and colour bar in fixed bounds."""
    side = SIDE
    return rrb.Spatial2DView(
        name=name, origin=origin,
        visual_bounds=rrb.VisualBounds2D(x_range=[-0.12 * side, 1.32 * side], y_range=[-0.14 * side, 1.1 * side]),
    )


def y_up_bounds(bounds: Matrix) -> rrb.VisualBounds2D:
    """View bounds for world bounds [[x_min, x_max], [y_min, y_max]]: the world is logged under a
    y-flip (Transform3D at .../world), so the view's y is -y."""
    (x_min, x_max), (y_min, y_max) = bounds
    return rrb.VisualBounds2D(x_range=[x_min, x_max], y_range=[-y_max, -y_min])


#: What the Scan view leaves out of the current step's: the paths across the whole world, the rays
#: (the returns and their pairing lines say it) and the estimate-to-truth lines.
SCAN_LEAVES = ("/world/robot/trajectory", "/world/robot/truth/trajectory", "/world/robot/dead_reckoning",
               "/world/measurements", "/world/landmarks/errors")


def current_view(name: str, origin: str, visual_bounds: rrb.VisualBounds2D, leave: tuple[str, ...] = ()) -> rrb.Spatial2DView:
    """The world at the cursor's step only (no past ellipses), seen from ``origin``'s frame: the
    root (the world's bounds) or ``/world/scan``, which the association logs at the robot; without
    the entities ``leave``."""
    return rrb.Spatial2DView(
        name=name,
        origin=origin,
        contents=[
            "+ /world/**", "- /world/robot/covariance/predicted", "- /world/robot/covariance/updated",
            "- /world/landmarks/covariance/history", *(f"- {path}" for path in leave),
        ],
        visual_bounds=visual_bounds,
        overrides={
            "/world/measurements": now_only(),
            "/world/robot/trajectory": path_so_far(),
            "/world/reference/trajectory": path_so_far(),
            **{f"/world/association/{name}": now_only() for name in (*NOW, "mistakes")},
        },
    )


def history_view(name: str, prefix: str, visual_bounds: rrb.VisualBounds2D,
                 smoother_every: int | None = None) -> rrb.Spatial2DView:
    """The world under ``prefix`` ("" or "/runs/<name>") with every past step's ellipses at once,
    like the course's figure (and every trajectory segment: the path so far); the current pose,
    rays and moving means only at the cursor; the smoother's latest path and map (logged every
    ``smoother_every`` steps), not its pose."""
    origin = prefix or "/"
    return rrb.Spatial2DView(
        name=name,
        origin=origin,
        contents=[
            f"+ {prefix}/world/**",
            f"- {prefix}/world/measurements",
            f"- {prefix}/world/landmarks/pending",
            *(f"- {prefix}/world/association/{name}" for name in NOW),
            f"- {prefix}/world/region",
            f"- {prefix}/world/landmarks/outside_region",
            f"- {prefix}/world/robot/pose/**",
            f"- {prefix}/world/robot/covariance/current",
            f"- {prefix}/world/landmarks/covariance/current",  # History draws "history": the sets at its cadence
            f"- {prefix}/world/robot/truth/pose",
            f"- {prefix}/world/smoother/pose",
            f"- {prefix}/world/smoother/covariance/pose",
        ],
        time_ranges=path_so_far(),  # on every timeline: substep shows each correction's ellipses too
        visual_bounds=visual_bounds,
        overrides={
            **{f"{prefix}/world/landmarks/{name}": now_only() for name in ("estimates", "names", "errors")},
            f"{prefix}/world/robot/trajectory": path_so_far(),
            **({} if smoother_every is None else {
                f"{prefix}/world/smoother/{name}": last_of_every(smoother_every)
                for name in ("trajectory", "landmarks", "covariance/landmarks")
            }),
        },
    )


def legend_view() -> rrb.Spatial2DView:
    """Every colour the world views use, with its words (``legend.py``)."""
    return rrb.Spatial2DView(name="Legend", origin="/legend")


def try_view() -> rrb.TextDocumentView:
    """``play --watch``'s account of a try: what changed since the last one, every verdict."""
    return rrb.TextDocumentView(name="This try", origin="/watch")


def failed_try_blueprint() -> rrb.Blueprint:
    """A try of ``play --watch`` that recorded no run (a syntax error, a data file that does not
    parse): its account, and the log that holds the error."""
    return rrb.Blueprint(rrb.Vertical(try_view(), rrb.TextLogView(name="Log", origin="/log")), *panels())


def panels() -> tuple:
    """The viewer's panels as every slamviz layout leaves them: the time panel on ``step``,
    collapsed like the blueprint and selection panels, so the views get the room."""
    return (
        rrb.TimePanel(timeline="step", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
