"""The metrics' series: their names and colours, logged once, static, before the first step."""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.filters import FilterConfig, association_method
from slamviz.core.models import Invertible, Models
from slamviz.core.records import Dataset, Measurement
from slamviz.core.stats import band, chi2_log_survival
from slamviz.sinks.rerun import style

POSE_SIGMA_NAMES = ["sigma x (m)", "sigma y (m)"]
SIGMA_COLORS = [(240, 110, 90), (90, 160, 255)]  # x red, y blue: the views' names say so
BAND_NAMES = ["95% band, lower", "95% band, upper"]
AXES = ("x", "y", "theta")
#: NIS and NEES per dof are drawn on [0, CONSISTENCY_TOP], where their 95% bands read from a few
#: dof on; a value above it is marked at the top edge (``beyond``), never silently off the axis.
CONSISTENCY_TOP = 4.0
BEYOND_AT = 0.96 * CONSISTENCY_TOP
#: Where the updates' dof vary (each sees the landmarks it sees), a step's NIS is drawn as the
#: REFERENCE_DOF-dof NIS of the same tail probability, per dof, so that its 95% band is one pair of
#: lines (band(2) / 2 = [0.025, 3.69]) instead of a fence jumping with each step's own band.
REFERENCE_DOF = 2
MAPPED_NIS = "NIS per dof, as the 2-dof NIS of the same tail probability (the dof vary)"
MAPPED_NIS_VIEW = "NIS per dof, each step's as at 2 dof by its tail probability, 95% band grey"


def nis_at_reference(nis: float, dof: int) -> float:
    """A ``dof``-dof ``nis`` as the 2-dof NIS x of the same tail probability Q, per dof: a 2-dof
    chi-square has Q = exp(-x / 2), so x / 2 = -ln Q (``nis / 2`` itself when ``dof`` is 2)."""
    return -chi2_log_survival(nis, dof)


def band_style() -> rr.SeriesLines:
    """Grey lower and upper lines of a 95% band."""
    return rr.SeriesLines(names=BAND_NAMES, colors=[style.BAND, style.BAND])


def one(name: str) -> rr.SeriesLines:
    return rr.SeriesLines(names=[name], colors=[style.SERIES])


def beyond_style(name: str) -> rr.SeriesPoints:
    """Up-pointing marks at the top edge, at the steps where ``name`` is beyond the axis."""
    return rr.SeriesPoints(names=[f"{name} beyond {CONSISTENCY_TOP:g} (off the axis: the log has the value)"],
                           colors=[style.BEYOND], markers=["up"], marker_sizes=[6.0])


def beyond(value: float) -> float | None:
    """Where a value per dof is marked when it is off the axis, else None."""
    return BEYOND_AT if value > CONSISTENCY_TOP else None


def log_nis(scalar, nis: float, dof: int, mapped: bool) -> None:
    """An update's ``nis`` of ``dof`` dof, per dof (at REFERENCE_DOF where ``mapped``), through
    ``scalar(path, values)`` (``log_per_dof``)."""
    if mapped:
        log_per_dof(scalar, "metrics/nis", nis_at_reference(nis, dof), REFERENCE_DOF)
    else:
        log_per_dof(scalar, "metrics/nis", nis / dof, dof)


def log_per_dof(scalar, path: str, value: float, dof: int) -> None:
    """A consistency value per dof at ``path``, its 95% band (band(dof) / dof) at ``path``/band,
    and a mark at ``path``/beyond where it is off the axis (``beyond``)."""
    scalar(path, value)
    scalar(f"{path}/band", np.array(band(dof)) / dof)
    if (mark := beyond(value)) is not None:
        scalar(f"{path}/beyond", mark)


def dofs_vary(dataset: Dataset, models: Models, config: FilterConfig) -> bool:
    """Whether the updates' NIS can have different dof: always where the filter decides which
    landmarks a scan sees (association), places them later (a model one observation does not
    invert) or forgets them; else where the landmarks each line sees again differ in number."""
    if association_method(dataset, config) != "known" or config.forgetting.active:
        return True
    if not isinstance(models.measurement, Invertible):
        return True
    seen, counts = set(dataset.first.landmark_ids), set()
    for record in dataset.records:
        if isinstance(record, Measurement):
            counts.add(sum(j in seen for j in record.landmark_ids))
            seen.update(record.landmark_ids)
    return len(counts - {0}) > 1


def log_series_names(log, pose_truth: bool, ellipse_sigma: float, nis_mapped: bool = False) -> None:
    """Every metric's series names (``pose_truth``: also NEES and the pose errors; ``nis_mapped``:
    the NIS drawn at REFERENCE_DOF, ``nis_at_reference``)."""
    log("metrics/pose_sigma", rr.SeriesLines(names=POSE_SIGMA_NAMES, colors=SIGMA_COLORS), static=True)
    log("metrics/pose_sigma_theta", one("sigma theta (deg)"), static=True)
    log("metrics/landmark_variance", one("log10 total landmark variance (m^2)"), static=True)
    log("metrics/nis", one(MAPPED_NIS if nis_mapped else "NIS per dof"), static=True)
    log("metrics/nis/band", band_style(), static=True)
    log("metrics/nis/beyond", beyond_style("NIS per dof"), static=True)
    if not pose_truth:
        return
    log("metrics/nees", one("pose NEES per dof"), static=True)
    log("metrics/nees/band", band_style(), static=True)
    log("metrics/nees/beyond", beyond_style("pose NEES per dof"), static=True)
    for axis in AXES:
        unit = "deg" if axis == "theta" else "m"
        names = [f"error {axis} ({unit})", f"+{ellipse_sigma:g} sigma", f"-{ellipse_sigma:g} sigma"]
        log(f"metrics/error/{axis}", rr.SeriesLines(names=names, colors=[style.SERIES, style.BAND, style.BAND]), static=True)
