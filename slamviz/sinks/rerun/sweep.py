"""The recording of a parameter study: every run under ``runs/<name>/``, side by side."""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.filters import FilterConfig
from slamviz.core.models import models_for
from slamviz.core.numerics import Matrix
from slamviz.core.records import Dataset
from slamviz.sinks import drive
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.blueprint import history_view, panels, y_up_bounds
from slamviz.sinks.rerun.recorder import Recorder
from slamviz.studies.sweep import RunResult


def sweep_blueprint(results: list[RunResult], bounds: Matrix) -> rrb.Blueprint:
    """One tab per parameter: its runs' history views in a grid with the same bounds; the
    landmark variance of every run in one plot; the comparison table."""
    visual_bounds = y_up_bounds(bounds)
    by_parameter: dict[str, list[RunResult]] = {}
    for result in results:
        by_parameter.setdefault(result.run.parameter, []).append(result)
    tabs = []
    for parameter, group in by_parameter.items():
        views = [history_view(r.run.name, f"/runs/{r.run.path}", visual_bounds) for r in group]
        tabs.append(rrb.Grid(*views, name=parameter, grid_columns=min(3, len(views))))
    variance = rrb.TimeSeriesView(
        name="log10 total landmark variance (m^2), every run",
        origin="/runs",
        contents=[f"+ /runs/{r.run.path}/metrics/landmark_variance" for r in results],
    )
    table = rrb.TextDocumentView(name="Comparison", origin="/sweep/comparison")
    return rrb.Blueprint(
        rrb.Vertical(rrb.Tabs(*tabs), rrb.Horizontal(variance, table, column_shares=[1, 1]), row_shares=[3, 2]),
        *panels(),
    )


def log_sweep(
    rec: rr.RecordingStream, results: list[RunResult], dataset: Dataset, config: FilterConfig, ellipse_sigma: float, table: str
) -> None:
    """Every run with play's entities under its prefix, then the comparison table."""
    for i, result in enumerate(results):
        run_config = result.run.config(config)
        prefix = f"runs/{result.run.path}/"
        recorder = Recorder(rec, models_for(dataset, run_config.sigmas), run_config, ellipse_sigma=ellipse_sigma, prefix=prefix)
        drive(result.steps, dataset, [recorder])
        # after the recorder's own series names (static: the last logged wins): the run's, in its colour
        series = rr.SeriesLines(names=[result.run.name], colors=[style.RUNS[i % len(style.RUNS)]])
        rec.log(f"{prefix}metrics/landmark_variance", series, static=True)
    rec.log("sweep/comparison", rr.TextDocument(table, media_type=rr.MediaType.MARKDOWN), static=True)
