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
from slamviz.sinks.console import Progress, jacobians_said, say, status
from slamviz.sinks.rerun.compare import compare_blueprint, log_comparison
from slamviz.sinks.rerun.output import write_recording
from slamviz.studies.compare import CONSISTENT_MEAN_MAHALANOBIS, AgainstTruth, Comparison, compare


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "compare",
        help=help,
        description="Filter DATA (course data, a slamviz log with landmark ids, a simulated world, an iSAM or g2o "
        "file, or a named dataset such as victoria-park or plaza1) with the EKF, solve the same "
        "problem as a factor graph (every pose and landmark, the same prior, motion and "
        "measurement model) with gtsam's Levenberg-Marquardt, and report the landmarks' RMS "
        "difference, the mean Mahalanobis distance of that difference under the EKF's own "
        "covariance (at most about 1.25 for a consistent filter: the difference is smaller than "
        "the EKF's own error), the size of the EKF's ellipses against the "
        "optimum's marginals and both run times; with --truth (or truth in the data), both "
        "solutions' errors against it side by side, each with its NEES. The recording shows "
        "both maps and trajectories and the pose difference along the way; without a sink flag "
        "it is written to recordings/<DATA stem>-compare.rrd.",
    )
    options.add_filter_options(parser)
    parser.add_argument(
        "--ellipse-sigma", type=positive_float, default=3.0, metavar="N",
        help="draw the EKF's and the optimum's N-sigma landmark ellipses (default %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    options.add_sink_flags(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    options.check_study_outputs(args, "compare")
    dataset = options.load_inputs(args)
    if not dataset.identified:
        raise SlamvizError(f"compare: {dataset.path} has no landmark ids: the batch solution and the EKF are matched by them")
    if not dataset.k:
        raise SlamvizError(f"compare: {dataset.path} has no landmark sightings: there is no map to compare")
    config = options.config_from_args(args, dataset)
    if config.association.method not in ("auto", "known"):
        raise SlamvizError("compare: the batch solution and the EKF are matched by the file's landmark ids; "
                           "drop --association (play or eval score an association against those ids)")
    with Progress(2 * (len(dataset.records) + 1), "steps (EKF, then batch)") as bar:
        comparison = compare(dataset, config, bar.update)
    dead_reckoning = family_of(dataset).make(config.sigmas).dead_reckoning(np.array(config.initial_pose), dataset.records)
    default_path = Path("recordings") / f"{Path(args.data).stem}-compare.rrd"  # a named dataset: its name
    written = write_recording(
        options.target_from_args(args), compare_blueprint(comparison, dead_reckoning, args.ellipse_sigma), default_path,
        # the recording's table names the file, not the path it had here (a fetched dataset's is long and private)
        lambda rec: log_comparison(rec, comparison, dead_reckoning,
                                   markdown(table(dataset, config, comparison, Path(dataset.path).name)), args.ellipse_sigma),
    )
    if args.json:
        sys.stdout.write(json.dumps(as_json(dataset, config, comparison), allow_nan=False))
        sys.stdout.write("\n")
        return 0
    out = sys.stderr if args.stdout else None
    say(text(table(dataset, config, comparison)), out)
    if written:
        status(f"slamviz: wrote {written}", out)
    return 0


Table = tuple[str, list[tuple[str, str, str]], str, list[tuple[str, str]]]


def table(dataset: Dataset, config: FilterConfig, c: Comparison, shown: str | None = None) -> Table:
    """(heading, rows of (what, EKF, optimum), the difference's heading, its rows of (what,
    value)): under the data's path (or ``shown``), the EKF's update mode and Jacobians (where not
    the plain EKF's) said; with truth, both solutions side by side against it."""
    observations = sum(len(r.landmark_ids) for r in (dataset.first, *dataset.records) if isinstance(r, Measurement))
    e = c.errors
    worst = int(np.argmax(e.euclidean))
    d = c.pose_differences[-1]
    heading = (f"{shown or dataset.path}: {len(c.ekf_poses)} poses, {len(e.ids)} landmark{'s' * (len(e.ids) != 1)}, "
               f"{observations} observations")
    if len(e.ids) < len(c.batch.landmarks):
        heading += f" (the EKF placed {len(e.ids)} of the optimum's {len(c.batch.landmarks)}: both are scored on those)"
    sides = [("run time", f"{c.ekf_seconds:.2f} s", f"{c.batch.seconds:.2f} s"),
             ("gtsam LM: iterations, final error", "", f"{c.batch.iterations}, {c.batch.error:.6g}")]
    if c.truth is not None:
        sides += _against_truth(c.truth)
    differences = [
        ("landmarks", f"RMS {c.rms:.3f} m, max {e.euclidean[worst]:.3f} m (L{e.ids[worst]})"),
        (f"mean Mahalanobis, EKF's P (<= {CONSISTENT_MEAN_MAHALANOBIS:.2f}: consistent)", f"{e.mean_mahalanobis:.2f}"),
        ("ellipse size, EKF / optimum's (< 1: overconfident)", f"{c.ellipse_ratio:.2f}"),
        ("final pose", f"dx {d[0]:+.3f} m, dy {d[1]:+.3f} m, dtheta {d[2]:+.4f} rad"),
    ]
    return heading, sides, f"EKF - optimum ({config.update} update{jacobians_said(config)})", differences


def _against_truth(t: AgainstTruth) -> list[tuple[str, str, str]]:
    """Both solutions against the truth: landmark RMS error, landmark NEES per dof (each under
    its own covariance), position RMS and last error where the truth has poses."""
    rows = []
    if t.ekf is not None and t.batch is not None:
        rows.append(("landmark error vs truth", f"RMS {_rms(t.ekf.euclidean):.3f} m", f"RMS {_rms(t.batch.euclidean):.3f} m"))
        rows.append(("landmark NEES/dof (1: consistent)", f"{t.ekf.nees_per_dof:.2f}", f"{t.batch.nees_per_dof:.2f}"))
    if t.ekf_positions is not None:
        ekf, batch = t.ekf_positions, t.batch_positions
        rows.append(("position error vs truth", f"RMS {_rms(ekf):.3f} m", f"RMS {_rms(batch):.3f} m"))
        rows.append(("  at the last pose", f"{ekf[-1]:.3f} m", f"{batch[-1]:.3f} m"))
    return rows


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def text(t: Table) -> str:
    """The table in columns, for a terminal."""
    heading, sides, difference, rows = t
    lines = [heading, f"{'':54s}{'EKF':16s}optimum", *(f"{what:54s}{ekf:16s}{optimum}" for what, ekf, optimum in sides),
             f"{difference}:", *(f"{'  ' + what:54s}{value}" for what, value in rows)]
    return "\n".join(lines)


def markdown(t: Table) -> str:
    """The table as Markdown tables, for the recording's document (which wraps a long line)."""
    heading, sides, difference, rows = t
    both = "\n".join(f"| {what.strip()} | {ekf} | {optimum} |" for what, ekf, optimum in sides)
    one = "\n".join(f"| {what} | {value} |" for what, value in rows)
    return (f"# EKF against the batch optimum\n\n{heading}\n\n| | EKF | optimum |\n|---|---|---|\n{both}\n\n"
            f"| | {difference} |\n|---|---|\n{one}\n")


def as_json(dataset: Dataset, config: FilterConfig, c: Comparison) -> dict[str, object]:
    report: dict[str, object] = {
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
        "ellipse_ratio": c.ellipse_ratio,
        "final_pose_difference": c.pose_differences[-1].tolist(),
    }
    if (t := c.truth) is not None:
        truth: dict[str, object] = {}
        for name, errors, positions in (("ekf", t.ekf, t.ekf_positions), ("batch", t.batch, t.batch_positions)):
            side: dict[str, object] = {}
            if errors is not None:
                side |= {"landmark_rms_m": _rms(errors.euclidean), "landmark_nees_per_dof": errors.nees_per_dof}
            if positions is not None:
                side |= {"position_rms_m": _rms(positions), "last_position_m": float(positions[-1])}
            truth[name] = side
        report["against_truth"] = truth
    return report
