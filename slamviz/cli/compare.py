"""``slamviz compare``: the EKF against the batch optimum of the same problem (gtsam)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from slamviz.cli import options
from slamviz.cli.values import positive_float
from slamviz.core.filters import FilterConfig
from slamviz.core.models import family_of
from slamviz.core.records import Dataset, Measurement
from slamviz.errors import SlamvizError
from slamviz.sinks.console import jacobians_said, say
from slamviz.sinks.rerun.compare import compare_blueprint, log_comparison
from slamviz.sinks.rerun.output import write_recording
from slamviz.studies import batch
from slamviz.studies.compare import CONSISTENT_MEAN_MAHALANOBIS, Comparison, compare


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "compare",
        help=help,
        description="Filter DATA (an iSAM file such as victoria-park, or range-only data: plaza1, plaza2) with the EKF, solve the same "
        "problem as a factor graph (every pose and landmark, the same prior, odometry and "
        "measurement model) with gtsam's Levenberg-Marquardt, and report the landmarks' RMS "
        "difference, the mean Mahalanobis distance of that difference under the EKF's own "
        "covariance (about 1.25 for a consistent filter) and both run times. The recording shows "
        "both maps and trajectories and the pose difference along the way; without a sink flag "
        "it is written to recordings/<DATA stem>-compare.rrd.",
    )
    options.add_filter_options(parser)
    parser.add_argument(
        "--ellipse-sigma", type=positive_float, default=3.0, metavar="N",
        help="draw the EKF's N-sigma landmark ellipses (default %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    options.add_sink_flags(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    options.check_study_outputs(args, "compare")
    dataset = options.load_inputs(args)
    if family_of(dataset) not in batch.MODELS:
        raise SlamvizError(f"compare: {dataset.path} is not in the relative-pose model of iSAM and g2o files nor range-only "
                           "(plaza1, plaza2); the batch solution is built for those")
    if not dataset.k:
        raise SlamvizError(f"compare: {dataset.path} has no landmark sightings: there is no map to compare")
    config = options.config_from_args(args, dataset)
    if config.association.method not in ("auto", "known"):
        raise SlamvizError("compare: the batch solution and the EKF are matched by the file's landmark ids; "
                           "drop --association (play or eval score an association against those ids)")
    comparison = compare(dataset, config)
    dead_reckoning = family_of(dataset).make(config.sigmas).dead_reckoning(np.array(config.initial_pose), dataset.records)
    text = summary(dataset, config, comparison)
    default_path = Path("recordings") / f"{Path(dataset.path).stem}-compare.rrd"
    written = write_recording(
        options.target_from_args(args), compare_blueprint(comparison, dead_reckoning, args.ellipse_sigma), default_path,
        # the recording's table names the file, not the path it had here (a fetched dataset's is long and private)
        lambda rec: log_comparison(rec, comparison, dead_reckoning, markdown(summary(dataset, config, comparison,
                                                                                      Path(dataset.path).name)),
                                   args.ellipse_sigma),
    )
    if args.json:
        sys.stdout.write(json.dumps(as_json(dataset, config, comparison), allow_nan=False))
        sys.stdout.write("\n")
        return 0
    out = sys.stderr if args.stdout else None
    say(text, out)
    if written:
        say(f"slamviz: wrote {written}", out)
    return 0


def summary(dataset: Dataset, config: FilterConfig, c: Comparison, shown: str | None = None) -> str:
    """The figures, one per line, under the data's path (or ``shown``), the EKF's update mode and
    Jacobians (where not the plain EKF's) said."""
    observations = sum(len(r.landmark_ids) for r in (dataset.first, *dataset.records) if isinstance(r, Measurement))
    e = c.errors
    worst = int(np.argmax(e.euclidean))
    d = c.pose_differences[-1]
    return "\n".join([
        f"{shown or dataset.path}: {len(c.ekf_poses)} poses, {len(e.ids)} landmarks, {observations} observations",
        f"{'EKF (' + config.update + ' update)':28s}{c.ekf_seconds:.2f} s{jacobians_said(config)}",
        f"{'batch LM (gtsam)':28s}{c.batch.seconds:.2f} s ({c.batch.iterations} iterations, "
        f"final error {c.batch.error:.6g})",
        f"{'landmarks, EKF - batch':28s}RMS {c.rms:.3f} m, max {e.euclidean[worst]:.3f} m (L{e.ids[worst]})",
        f"{'mean Mahalanobis distance':28s}{e.mean_mahalanobis:.2f} under the EKF's covariance "
        f"(about {CONSISTENT_MEAN_MAHALANOBIS:.2f} if it were consistent)",
        f"{'final pose, EKF - batch':28s}dx {d[0]:+.3f} m, dy {d[1]:+.3f} m, dtheta {d[2]:+.4f} rad",
    ])


def markdown(text: str) -> str:
    lines = text.splitlines()
    return "# EKF against the batch optimum\n\n" + lines[0] + "\n\n```\n" + "\n".join(lines[1:]) + "\n```\n"


def as_json(dataset: Dataset, config: FilterConfig, c: Comparison) -> dict[str, object]:
    return {
        "data": dataset.path,
        "jacobians": config.jacobians,
        "poses": len(c.ekf_poses),
        "landmarks": len(c.errors.ids),
        "ekf_s": c.ekf_seconds,
        "batch_s": c.batch.seconds,
        "batch_iterations": c.batch.iterations,
        "batch_error": c.batch.error,
        "landmark_rms_m": c.rms,
        "landmark_max_m": float(c.errors.euclidean.max()),
        "mean_mahalanobis": c.errors.mean_mahalanobis,
        "final_pose_difference": c.pose_differences[-1].tolist(),
    }
