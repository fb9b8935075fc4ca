"""The recording of a parameter study: every run under ``runs/<name>/``, side by side."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.filters import FilterConfig
from slamviz.core.models import models_for
from slamviz.core.numerics import Matrix
from slamviz.core.records import Dataset
from slamviz.sinks import drive
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.blueprint import history_view, panels, y_up_bounds
from slamviz.sinks.rerun.names import extents
from slamviz.sinks.rerun.recorder import Recorder
from slamviz.sinks.rerun.world import log_grid, union
from slamviz.studies.sweep import RunResult


PAD = 0.05  # beyond the ellipses' extent, a share of its larger side
PANEL_PX = 450  # a run's panel, three abreast in a figure: its x numbers are thinned to fit it


def sweep_blueprint(results: list[RunResult], shared: Matrix) -> rrb.Blueprint:
    """One tab per parameter: its runs' history views in a grid with the same bounds, ``shared``
    (``shared_bounds``); the landmark variance of every run in one plot; the comparison table."""
    visual_bounds = y_up_bounds(shared)
    groups = by_parameter(results)
    tabs = []
    for parameter, group in groups.items():
        views = [history_view(r.run.name, f"/runs/{r.run.path}", visual_bounds) for r in group]
        tabs.append(rrb.Grid(*views, name=parameter, grid_columns=min(3, len(views))))
    variance = rrb.Grid(  # a Grid: a Horizontal inside the Horizontal below would be merged into it, name and all
        *(rrb.TimeSeriesView(
            name=plot_name(parameter, group),
            origin="/runs", contents=[f"+ /runs/{r.run.path}/metrics/landmark_variance" for r in group],
            plot_legend=rrb.PlotLegend(visible=False),  # the name says which colour is which: nothing over the data
        ) for parameter, group in groups.items()),
        name="log10 total landmark variance (m^2), every run", grid_columns=min(3, len(groups)),
    )
    table = rrb.TextDocumentView(name="Comparison", origin="/sweep/comparison")
    return rrb.Blueprint(
        rrb.Vertical(rrb.Tabs(*tabs), rrb.Horizontal(variance, table, column_shares=[1, 1]), row_shares=[3, 2]),
        *panels(),
    )


HUES = {1: ["white"], 2: ["blue", "orange"], 3: ["blue", "white", "orange"]}  # ``style.run_colors``'s, named


def plot_name(parameter: str, group: list[RunResult]) -> str:
    """A parameter's variance plot's name, which says which colour is which run (no legend)."""
    values = [r.run.name.split("=", 1)[1] for r in ranked(group)]
    if len(values) in HUES:
        return f"{parameter}: " + ", ".join(f"{v} {hue}" for v, hue in zip(values, HUES[len(values)]))
    return f"{parameter}: {values[0]} blue, through white, to {values[-1]} orange"


def ranked(group: list[RunResult]) -> list[RunResult]:
    """A parameter's runs by value, smallest first (values that are not numbers keep their order)."""
    try:
        return sorted(group, key=lambda r: float(r.run.value) if not isinstance(r.run.value, tuple) else r.run.value)
    except (TypeError, ValueError):
        return list(group)


def by_parameter(results: list[RunResult]) -> dict[str, list[RunResult]]:
    """The runs of each parameter, in the study's order."""
    groups: dict[str, list[RunResult]] = {}
    for result in results:
        groups.setdefault(result.run.parameter, []).append(result)
    return groups


def run_colors(results: list[RunResult]) -> dict[str, tuple[int, int, int]]:
    """Each run's colour in its parameter's plot: by the rank of its value (``style.run_colors``)."""
    colors = {}
    for group in by_parameter(results).values():
        colors |= {r.run.name: c for r, c in zip(ranked(group), style.run_colors(len(group)))}
    return colors


def shared_bounds(results: list[RunResult], bounds: Matrix, sigma: float) -> Matrix:
    """What every run's panel shows: ``bounds`` (``world_bounds``) widened to hold every run's ellipses."""
    return union(bounds, ellipses_extent(results, sigma))


def ellipses_extent(results: list[RunResult], sigma: float) -> Matrix:
    """[[x_min, x_max], [y_min, y_max]] of every pose and landmark ``sigma`` ellipse of every run
    at every step: each mean +- sigma sqrt of its variances (the ellipse's bounding box)."""
    low, high = np.full(2, np.inf), np.full(2, -np.inf)
    for result in results:
        for _, state in result.steps:
            means = np.r_[state.x[:2], state.x[3:]].reshape(-1, 2)  # the pose's position, then each landmark's
            variances = np.diagonal(state.P)
            half = extents(np.r_[variances[:2], variances[3:]], sigma)
            low, high = np.minimum(low, (means - half).min(axis=0)), np.maximum(high, (means + half).max(axis=0))
    pad = PAD * (high - low).max()  # the lines' width, and room for the grid's numbers
    return np.stack([low - pad, high + pad], axis=1)


def log_sweep(
    rec: rr.RecordingStream, results: list[RunResult], dataset: Dataset, config: FilterConfig, ellipse_sigma: float,
    shared: Matrix, table: str,
) -> None:
    """Every run with play's entities under its prefix, each run's grid numbered on the panels'
    ``shared`` bounds (``sweep_blueprint``'s), then the comparison table; ``config``: the study's own."""
    colors = run_colors(results)
    for result in results:
        run_config = result.run.config(config)
        prefix = f"runs/{result.run.path}/"
        recorder = Recorder(rec, models_for(dataset, run_config.sigmas), run_config, ellipse_sigma=ellipse_sigma, prefix=prefix)
        drive(result.steps, dataset, [recorder])
        log_grid(recorder.log, shared, view_px=PANEL_PX)  # on the panels' shared edges, not on this run's frame
        # after the recorder's own series names (static: the last logged wins): the run's, in its colour
        series = rr.SeriesLines(names=[result.run.name], colors=[colors[result.run.name]])
        rec.log(f"{prefix}metrics/landmark_variance", series, static=True)
    rec.log("sweep/comparison", rr.TextDocument(table, media_type=rr.MediaType.MARKDOWN), static=True)
