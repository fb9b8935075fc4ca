"""The comparison's recording: the EKF's map and the batch optimum's, one over the other, static,
and the pose difference along the trajectory on a ``pose`` timeline."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.numerics import Matrix, ellipse_points
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.blueprint import y_up_bounds
from slamviz.sinks.rerun.world import bounds_of, log_grid
from slamviz.studies.compare import Comparison

POSE_DIFFERENCE_NAMES = ["|position| (m)", "heading (rad)"]


def map_bounds(comparison: Comparison, dead_reckoning: Matrix, ellipse_sigma: float) -> Matrix:
    """Both trajectories, both maps' landmarks and the dead reckoning, with room for the ellipses."""
    errors = comparison.errors
    reach = ellipse_sigma * np.sqrt(np.maximum(  # each ellipse's half extent, the larger of the two
        np.diagonal(errors.covariances, axis1=1, axis2=2),
        np.diagonal([comparison.batch.covariances[j] for j in errors.ids], axis1=1, axis2=2),
    ))
    return bounds_of(np.vstack([comparison.ekf_poses[:, :2], comparison.batch.poses[:, :2], dead_reckoning[:, :2],
                                errors.estimates - reach, errors.estimates + reach, errors.truth]))


def compare_blueprint(comparison: Comparison, dead_reckoning: Matrix, ellipse_sigma: float = 3.0) -> rrb.Blueprint:
    """The maps (``map_bounds``), the pose difference, the table."""
    bounds = map_bounds(comparison, dead_reckoning, ellipse_sigma)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="EKF (white, green ellipses), batch optimum (gold, its marginals), dead reckoning (violet)", origin="/",
                                  contents=["+ /world/**"], visual_bounds=y_up_bounds(bounds)),
                rrb.TimeSeriesView(name="EKF pose - batch pose", origin="/metrics/pose_difference"),
                row_shares=[3, 1],
            ),
            rrb.TextDocumentView(name="Comparison", origin="/comparison"),
            column_shares=[2.4, 1.6],
        ),
        rrb.TimePanel(timeline="pose", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def log_comparison(
    rec: rr.RecordingStream, comparison: Comparison, dead_reckoning: Matrix, table: str, ellipse_sigma: float
) -> None:
    """Both maps and trajectories, both ellipses (the EKF's P_jj, the optimum's marginals) and a
    red line from each EKF landmark to the batch's; the pose difference at every pose in one
    column send."""
    rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    log_grid(rec.log, map_bounds(comparison, dead_reckoning, ellipse_sigma))  # metres, as play's views
    errors = comparison.errors
    labels = [f"L{j}" for j in errors.ids]
    ekf, batch = errors.estimates, errors.truth
    static = {
        "world/ekf/landmarks": rr.Points2D(ekf, colors=style.ESTIMATE, radii=style.POINT, labels=labels),
        "world/ekf/covariance": rr.LineStrips2D(
            ellipse_points(ekf, errors.covariances, ellipse_sigma), colors=style.UPDATED_LANDMARK, radii=style.LINE
        ),
        "world/ekf/trajectory": rr.LineStrips2D([comparison.ekf_poses[:, :2]], colors=style.ESTIMATE, radii=style.LINE),
        "world/batch/landmarks": rr.Points2D(batch, colors=style.BATCH, radii=style.TRUTH_POINT),
        "world/batch/covariance": rr.LineStrips2D(
            ellipse_points(batch, np.array([comparison.batch.covariances[j] for j in errors.ids]), ellipse_sigma),
            colors=style.BATCH, radii=style.THIN,
        ),
        "world/batch/trajectory": rr.LineStrips2D([comparison.batch.poses[:, :2]], colors=style.BATCH, radii=style.THIN),
        "world/difference": rr.LineStrips2D(np.stack([ekf, batch], axis=1), colors=style.DIFFERENCE, radii=style.THIN),
        "world/dead_reckoning": rr.LineStrips2D([dead_reckoning[:, :2]], colors=style.DEAD_RECKONING, radii=style.THIN),
        "comparison": rr.TextDocument(table, media_type=rr.MediaType.MARKDOWN),
        "metrics/pose_difference": rr.SeriesLines(names=POSE_DIFFERENCE_NAMES),
    }
    for path, archetype in static.items():
        rec.log(path, archetype, static=True)
    d = comparison.pose_differences
    series = np.stack([np.hypot(d[:, 0], d[:, 1]), d[:, 2]], axis=1)
    rec.send_columns(
        "metrics/pose_difference",
        indexes=[rr.TimeColumn("pose", sequence=np.arange(len(series)))],
        columns=rr.Scalars.columns(scalars=series),
    )
