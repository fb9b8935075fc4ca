"""Recording of a Monte Carlo consistency study: averaged NEES and NIS per step with their bands."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.consistency import Averaged
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.blueprint import CONSISTENCY_RANGE, panels, plot
from slamviz.sinks.rerun.metrics import band_style
from slamviz.studies.montecarlo import Consistency


def consistency_blueprint(result: Consistency) -> rrb.Blueprint:
    """The averaged NEES and NIS per degree of freedom, their bands and every value in view, and
    the summary."""
    return rrb.Blueprint(
        rrb.Vertical(
            plot("Average pose NEES per dof, 95% band grey", "/consistency/nees", value_range(result.nees)),
            plot("Average NIS per dof, 95% band grey", "/consistency/nis", value_range(result.nis)),
            rrb.TextDocumentView(name="Summary", origin="/consistency/summary"),
            row_shares=[2, 2, 1],
        ),
        *panels(),
    )


def value_range(averaged: Averaged) -> tuple[float, float]:
    """The plot's range: ``CONSISTENCY_RANGE``, stretched to hold every averaged value per dof (a
    badly tuned filter's NEES per dof of 40-70 was only a grey band on [0, 4])."""
    dof = np.asarray(averaged.dof, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_dof = np.concatenate([averaged.mean / dof, (averaged.bands / dof[:, None]).ravel()])
    finite = per_dof[np.isfinite(per_dof)]
    top = max(CONSISTENCY_RANGE[1], 1.1 * float(finite.max())) if finite.size else CONSISTENCY_RANGE[1]
    return CONSISTENCY_RANGE[0], top


def log_consistency(rec: rr.RecordingStream, result: Consistency, summary: str) -> None:
    """Each averaged curve and its band on the ``step`` timeline, and the summary text."""
    rec.log("consistency/summary", rr.TextDocument(f"```\n{summary}\n```", media_type=rr.MediaType.MARKDOWN), static=True)
    for name, averaged in (("nees", result.nees), ("nis", result.nis)):
        _log_curve(rec, f"consistency/{name}", averaged)


def averaged_name(path: str) -> str:
    return path.rsplit("/", 1)[-1].upper()


def _log_curve(rec: rr.RecordingStream, path: str, averaged: Averaged) -> None:
    rec.log(f"{path}/band", band_style(), static=True)
    rec.log(f"{path}/mean", rr.SeriesLines(names=[f"mean of {averaged_name(path)} per dof"], colors=[style.SERIES]), static=True)
    steps = np.flatnonzero(~np.isnan(averaged.mean))
    times = rr.TimeColumn("step", sequence=steps)
    dof = np.asarray(averaged.dof, dtype=np.float64)[steps]  # per degree of freedom, as play's
    rec.send_columns(f"{path}/mean", indexes=[times], columns=rr.Scalars.columns(scalars=averaged.mean[steps] / dof))
    bands = averaged.bands[steps] / dof[:, None]
    rec.send_columns(f"{path}/band", indexes=[times], columns=rr.Scalars.columns(scalars=bands).partition([2] * len(steps)))
