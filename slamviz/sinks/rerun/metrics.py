"""The metrics' series: their names and colours, logged once, static, before the first step."""

from __future__ import annotations

import rerun as rr

from slamviz.sinks.rerun import style

POSE_SIGMA_NAMES = ["sigma x (m)", "sigma y (m)"]
SIGMA_COLORS = [(240, 110, 90), (90, 160, 255)]  # x red, y blue: the views' names say so
BAND_NAMES = ["95% band, lower", "95% band, upper"]
AXES = ("x", "y", "theta")
#: NIS and NEES per dof are drawn on [0, CONSISTENCY_TOP], where their 95% bands read from a few
#: dof on; a value above it is marked at the top edge (``beyond``), never silently off the axis.
CONSISTENCY_TOP = 4.0
BEYOND_AT = 0.96 * CONSISTENCY_TOP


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


def log_series_names(log, pose_truth: bool, ellipse_sigma: float) -> None:
    """Every metric's series names (``pose_truth``: also NEES and the pose errors)."""
    log("metrics/pose_sigma", rr.SeriesLines(names=POSE_SIGMA_NAMES, colors=SIGMA_COLORS), static=True)
    log("metrics/pose_sigma_theta", one("sigma theta (deg)"), static=True)
    log("metrics/landmark_variance", one("log10 total landmark variance (m^2)"), static=True)
    log("metrics/nis", one("NIS per dof"), static=True)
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
