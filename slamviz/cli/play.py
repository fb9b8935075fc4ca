"""``slamviz play``: run the filter and record every predict and update step for Rerun."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from slamviz.cli import watch
from slamviz.cli.config_file import with_config
from slamviz.cli.student_play import check_student_options, record_student, try_student
from slamviz.cli.export_tum import add_tum_options, tum_sinks, write_tum
from slamviz.cli.options import (
    add_filter_options,
    add_python_option,
    add_sink_flags,
    check_substeps,
    config_from_args,
    load_inputs,
    target_from_args,
)
from slamviz.cli.values import positive_float, positive_int, timeout_seconds
from slamviz.cli.watch import add_watch_options
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.records import Dataset
from slamviz.errors import SlamvizError
from slamviz.sinks.console import Progress, error_means, quiet, run_notes, say, status, summary
from slamviz.sinks.rerun.blueprint import play_blueprint
from slamviz.sinks.rerun.output import open_recording
from slamviz.sinks.rerun.record import record_run
from slamviz.sinks.rerun.legend import play_legend
from slamviz.sinks.rerun.smoother import SmootherView, default_every, merged
from slamviz.sinks.stopping import StopRequests
from slamviz.studies.smoother import Smoother
from slamviz.teaching.student import DEFAULT_TIMEOUT

DEFAULT_FOLDER = Path("recordings")


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "play",
        help=help,
        description="Run EKF-SLAM over DATA and record every step (trajectory, pose and landmark "
        "ellipses, measurements, P heatmaps, metrics, evaluation) for the Rerun viewer. "
        "With --save FILE the recording is written there (atomically: an existing file is "
        "replaced only by a complete, verified recording). With no sink flag a viewer is "
        "spawned when a display is available; otherwise (or with --headless) the recording "
        "is written to recordings/<DATA stem>.rrd.",
    )
    add_filter_options(parser)
    parser.add_argument(
        "--ellipse-sigma",
        type=positive_float,
        default=3.0,
        metavar="N",
        help="draw N-sigma covariance ellipses (default %(default)s, as the course)",
    )
    parser.add_argument(
        "--filter",
        metavar="STUDENT.py",
        help="run your own filter (the course's warp2pi, init_landmarks, predict, update) instead "
        "of slamviz's, recorded the same way, beside the reference: the console names the first "
        "step and function that departs from it; exit 1 if one does",
    )
    parser.add_argument(
        "--timeout",
        type=timeout_seconds,
        default=DEFAULT_TIMEOUT,
        metavar="S",
        help="with --filter: seconds one call of your function may take before it is stopped and "
        "reported (default %(default)s)",
    )
    add_python_option(parser)
    parser.add_argument(
        "--heatmap-every",
        type=positive_int,
        metavar="N",
        help="log the P and correlation heatmaps every N steps and at the last (default: every "
        "step up to 100 landmarks, else about 10 times per run up to 1000, fewer as k^2 above: "
        "at 5000 the first step and the last); above 512 states they are "
        "max-abs pooled by whole landmarks to at most 512 x 512 and stored as float16",
    )
    parser.add_argument(
        "--ellipses-every",
        type=positive_int,
        metavar="N",
        help="log every landmark's ellipse at every N-th update and at the last step (default: every "
        "update while all of them stay within 2 million points, else the N that keeps them there; "
        "Victoria Park: 7); --substeps logs them at every correction regardless. History draws every "
        "M-th of these sets, so that it holds at most 200 000 points (the course: all; Victoria Park: every 9th)",
    )
    parser.add_argument(
        "--substeps",
        action="store_true",
        help="also record each landmark's correction as its own tick on a 'substep' timeline "
        "(sequential update mode), to watch the filter absorb one observation at a time",
    )
    parser.add_argument(
        "--smoother",
        choices=["isam2"],
        help="also run a smoother over the same records (gtsam's ISAM2, with the same prior, motion and "
        "sensor model; needs the optional gtsam package) and record its pose, sigmas, path, map and "
        "marginal ellipses in chartreuse beside the EKF's, and the EKF's distance from it; after the "
        "last step Levenberg-Marquardt over the whole graph takes it to the batch optimum (the console says "
        "if it did not converge)",
    )
    parser.add_argument(
        "--smoother-every",
        type=positive_int,
        metavar="N",
        help="with --smoother: its whole path, map and landmark marginals every N steps and at the last "
        "(default: every step up to 100 steps, else about 100 times per run, fewer for big maps: at most "
        "20 000 landmark marginals in all; Victoria Park: every 103rd); "
        "its pose and pose marginal are logged at every step",
    )
    add_watch_options(parser)
    add_tum_options(parser)
    add_sink_flags(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    if args.watch:
        return watch.main(args)
    args = with_config(args)
    dataset = load_inputs(args)  # all parsing before anything is recorded
    config = config_from_args(args, dataset)
    check_substeps(args, config)
    default_path = DEFAULT_FOLDER / f"{Path(args.data).stem}.rrd"  # a named dataset: its name
    if args.filter:
        return _play_student(args, dataset, config, default_path)
    smoother = _smoother(args, dataset, config)  # before the recording opens: a missing gtsam is one line
    every = None if smoother is None else args.smoother_every or default_every(len(dataset.records) + 1, dataset.k)
    tum = tum_sinks(args, dataset, config)
    engine = filter_for(dataset, config)
    with StopRequests() as stop:
        with open_recording(target_from_args(args), play_blueprint(dataset, config, smoother_every=every), default_path) as (rec, written):
            views = [] if smoother is None else [
                SmootherView(rec, smoother, every, args.ellipse_sigma, play_legend(dataset, config, engine.models, every))
            ]
            errors = record_run(
                rec, dataset, config, ellipse_sigma=args.ellipse_sigma, substeps=args.substeps,
                heatmap_every=args.heatmap_every, ellipses_every=args.ellipses_every, filter=engine,
                sinks=[*views, Progress(), *tum, stop],
                refit=lambda bounds, tops: play_blueprint(dataset, config, bounds=bounds, smoother_every=every,
                                                          tops=merged(tops, *(view.tops for view in views))),
            )
            stop.check()
        stop.check()  # a signal during the final flush or verification
        write_tum(tum, sys.stderr if args.stdout else None)
        # still inside: a signal once the output is in place is dropped, not the default kill
        out = sys.stderr if args.stdout else None
        status(summary(len(dataset.records) + 1, written, errors), out)
        if quiet() and errors is not None:  # -q drops what was done, not the result
            say(f"slamviz: {error_means(errors)}", out)
        for note in run_notes(engine):  # warnings (landmarks never placed) and association's scores: kept by -q
            say(note, out)
        for view in views:
            say(view.summary(engine), out)
    return 0


def _smoother(args: argparse.Namespace, dataset: Dataset, config: FilterConfig) -> Smoother | None:
    """``--smoother``'s, refused in one line where it can't run beside this filter."""
    if not args.smoother:
        if args.smoother_every:
            raise SlamvizError("play: --smoother-every sets the cadence of --smoother's map; add --smoother isam2")
        return None
    if args.substeps:
        raise SlamvizError("play: --substeps ticks each correction on its own, and the smoother takes a line of "
                           "measurements as one update: drop one of them")
    if not dataset.identified or config.association.method not in ("auto", "known"):
        raise SlamvizError("play: --smoother builds its graph from the data's landmark ids; this run needs its own "
                           "association (scans, or --association nn/jcbb): drop --smoother")
    return Smoother(dataset, config)


def _play_student(args: argparse.Namespace, dataset: Dataset, config: FilterConfig, default_path: Path) -> int:
    """``--filter``: record the student's run and its difference from the reference; report each
    function that departs, or where the student's run stopped."""
    check_student_options(args, dataset, config)
    attempt = try_student(args, dataset, config)
    written, errors = None, None
    if attempt.start_failure is None:
        with StopRequests() as stop, open_recording(target_from_args(args), play_blueprint(dataset, config, comparison=True),
                                                    default_path) as (rec, written):
            errors = record_student(rec, attempt, dataset, config, args.ellipse_sigma, [stop])
        stop.check()
    lines, code = attempt.report(len(dataset.records) + 1, written, errors)
    for line in lines:
        say(line, sys.stderr if args.stdout else None)
    return code
