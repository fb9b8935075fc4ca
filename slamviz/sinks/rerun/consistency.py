"""Recording of a Monte Carlo consistency study: averaged NEES and NIS per step with their bands,
one curve per Jacobian choice run on the same draws (``filters.jacobians``)."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.consistency import Averaged
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.blueprint import CONSISTENCY_RANGE, panels, plot
from slamviz.sinks.rerun.metrics import band_style
from slamviz.studies.montecarlo import Consistency


def consistency_blueprint(results: dict[str, Consistency]) -> rrb.Blueprint:
    """The averaged NEES and NIS per degree of freedom of each Jacobian choice in ``results``, their
    band and every value in view, and the summary."""
    nees = [r.nees for r in results.values()]
    nis = [r.nis for r in results.values()]
    colours = ", ".join(f"{style.JACOBIANS[c][1]} {c}" for c in results)  # the title names them: no legend
    said = ", 95% band grey" if len(results) == 1 else f": {colours}; 95% band grey"
    return rrb.Blueprint(
        rrb.Vertical(
            plot(f"Average pose NEES per dof{said}", "/consistency/nees", value_range(*nees)),
            plot(f"Average NIS per dof{said}", "/consistency/nis", value_range(*nis)),
            rrb.TextDocumentView(name="Summary", origin="/consistency/summary"),
            row_shares=[2, 2, 1],
        ),
        *panels(),
    )


def value_range(*curves: Averaged) -> tuple[float, float]:
    """The plot's range: ``CONSISTENCY_RANGE``, stretched to hold every averaged value per dof of
    every curve (a badly tuned filter's NEES per dof of 40-70 was only a grey band on [0, 4])."""
    with np.errstate(divide="ignore", invalid="ignore"):
        per_dof = np.concatenate([
            np.concatenate([a.mean / a.dof, (a.bands / a.dof[:, None]).ravel()]) for a in curves
        ])
    finite = per_dof[np.isfinite(per_dof)]
    top = max(CONSISTENCY_RANGE[1], 1.1 * float(finite.max())) if finite.size else CONSISTENCY_RANGE[1]
    return CONSISTENCY_RANGE[0], top


def log_consistency(rec: rr.RecordingStream, results: dict[str, Consistency], summary: str) -> None:
    """Each choice's averaged curves at ``consistency/{nees,nis}/<choice>``, the band they share
    (the same runs and dof) at ``.../band``, on the ``step`` timeline, and the summary text."""
    rec.log("consistency/summary", rr.TextDocument(f"```\n{summary}\n```", media_type=rr.MediaType.MARKDOWN), static=True)
    for name in ("nees", "nis"):
        curves = {choice: getattr(result, name) for choice, result in results.items()}
        _log_band(rec, f"consistency/{name}", next(iter(curves.values())))
        for choice, averaged in curves.items():
            label = f"mean of {name.upper()} per dof" + (f", {choice} Jacobians" if len(curves) > 1 else "")
            rec.log(f"consistency/{name}/{choice}", rr.SeriesLines(names=[label], colors=[style.JACOBIANS[choice][0]]), static=True)
            steps = _known(averaged)
            rec.send_columns(f"consistency/{name}/{choice}", indexes=[_times(steps)],
                             columns=rr.Scalars.columns(scalars=averaged.mean[steps] / averaged.dof[steps]))


def _known(averaged: Averaged) -> np.ndarray:
    return np.flatnonzero(~np.isnan(averaged.mean))


def _times(steps: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn("step", sequence=steps)


def _log_band(rec: rr.RecordingStream, path: str, averaged: Averaged) -> None:
    rec.log(f"{path}/band", band_style(), static=True)
    steps = _known(averaged)
    bands = averaged.bands[steps] / averaged.dof[steps][:, None]  # per degree of freedom, as play's
    rec.send_columns(f"{path}/band", indexes=[_times(steps)], columns=rr.Scalars.columns(scalars=bands).partition([2] * len(steps)))
