"""Recording of a Monte Carlo consistency study: averaged NEES and NIS per step with their bands."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.consistency import Averaged
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.blueprint import panels
from slamviz.sinks.rerun.recorder import band_style
from slamviz.studies.montecarlo import Consistency


def consistency_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.TimeSeriesView(name="Average pose NEES", origin="/consistency/nees"),
            rrb.TimeSeriesView(name="Average NIS", origin="/consistency/nis"),
            rrb.TextDocumentView(name="Summary", origin="/consistency/summary"),
            row_shares=[2, 2, 1],
        ),
        *panels(),
    )


def log_consistency(rec: rr.RecordingStream, result: Consistency, summary: str) -> None:
    """Each averaged curve and its band on the ``step`` timeline, and the summary text."""
    rec.log("consistency/summary", rr.TextDocument(f"```\n{summary}\n```", media_type=rr.MediaType.MARKDOWN), static=True)
    for name, averaged in (("nees", result.nees), ("nis", result.nis)):
        _log_curve(rec, f"consistency/{name}", averaged)


def averaged_name(path: str) -> str:
    return path.rsplit("/", 1)[-1].upper()


def _log_curve(rec: rr.RecordingStream, path: str, averaged: Averaged) -> None:
    rec.log(f"{path}/band", band_style(), static=True)
    rec.log(f"{path}/mean", rr.SeriesLines(names=[f"mean of {averaged_name(path)}"], colors=[style.SERIES]), static=True)
    steps = np.flatnonzero(~np.isnan(averaged.mean))
    times = rr.TimeColumn("step", sequence=steps)
    rec.send_columns(f"{path}/mean", indexes=[times], columns=rr.Scalars.columns(scalars=averaged.mean[steps]))
    rec.send_columns(
        f"{path}/band", indexes=[times], columns=rr.Scalars.columns(scalars=averaged.bands[steps]).partition([2] * len(steps))
    )
