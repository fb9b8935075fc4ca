"""``slamviz play``: run the filter and record every predict and update step for Rerun."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import rerun as rr

from slamviz.cli.options import (
    add_filter_options,
    config_from_args,
    load_inputs,
    positive_float,
    positive_int,
)
from slamviz.console import say, summary
from slamviz.errors import SlamvizError
from slamviz.evaluation import landmark_errors
from slamviz.filter_models import RELATIVE_POSE_FORMATS, course_models
from slamviz.recorder import Recorder, default_blueprint, world_bounds
from slamviz.recorder.documents import description, evaluation
from slamviz.recorder.output import open_recording
from slamviz.recorder.recorder import log_difference
from slamviz.recorder.session import record
from slamviz.stopping import StopRequests
from slamviz.student import load_student
from slamviz.student_run import TOLERANCE, judge, run_student

DEFAULT_FOLDER = Path("recordings")


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "play",
        help="record every predict and update step for the Rerun viewer",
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
        "--heatmap-every",
        type=positive_int,
        metavar="N",
        help="log the P and correlation heatmaps every N steps and at the last (default: every "
        "step up to 100 landmarks, else about 10 times per run); above 512 states they are "
        "max-abs pooled to 512 x 512 and stored as float16",
    )
    parser.add_argument(
        "--ellipses-every",
        type=positive_int,
        metavar="N",
        help="log every landmark's ellipse at every N-th update and at the last step (default: every "
        "update while all of them stay within 2 million points, else the N that keeps them there; "
        "Victoria Park: 7); --substeps logs them at every correction regardless",
    )
    parser.add_argument(
        "--substeps",
        action="store_true",
        help="also record each landmark's correction as its own tick on a 'substep' timeline "
        "(sequential update mode), to watch the filter absorb one observation at a time",
    )
    rr.script_add_args(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    dataset, truth = load_inputs(args)  # all parsing before anything is recorded
    config = config_from_args(args, dataset)
    if args.substeps and config.update != "sequential":
        raise SlamvizError("play: --substeps shows the sequential update landmark by landmark; drop --update batch")
    blueprint = default_blueprint(
        world_bounds(dataset, config, truth), pose_truth=truth is not None and truth.poses is not None
    )
    default_path = DEFAULT_FOLDER / f"{Path(dataset.path).stem}.rrd"
    if args.filter and dataset.format in RELATIVE_POSE_FORMATS:
        raise SlamvizError(f"play: --filter runs the course's functions, which take course-format data, not {dataset.path}")
    if args.filter:
        return _play_student(args, dataset, truth, config, default_path)
    with StopRequests() as stop:
        with open_recording(args, blueprint, default_path) as (rec, written):
            errors = record(
                rec, dataset, config, truth, args.ellipse_sigma, stop, args.substeps, args.heatmap_every, args.ellipses_every
            )
            stop.check()
        stop.check()  # a signal during the final flush or verification
    say(summary(len(dataset.records) + 1, written, errors), sys.stderr if args.stdout else None)
    return 0


def _play_student(args, dataset, truth, config, default_path) -> int:
    """``--filter``: record the student's run and its difference from the reference; report."""
    if args.substeps or args.update != "sequential" or args.init_cross_cov != "zero" or args.heatmap_every or args.ellipses_every:
        raise SlamvizError(
            "play: --filter compares with the reference in both update modes itself, with the course's "
            "zero initial cross-covariance, step by step; drop --update, --init-cross-cov, --substeps, "
            "--heatmap-every and --ellipses-every"
        )
    student = load_student(args.filter)
    run = run_student(student, dataset, config)
    verdict = judge(run, dataset, config)
    blueprint = default_blueprint(world_bounds(dataset, config, truth), pose_truth=False, comparison=True)
    with StopRequests() as stop, open_recording(args, blueprint, default_path) as (rec, written):
        recorder = Recorder(rec, course_models(config.sigmas), ellipse_sigma=args.ellipse_sigma, truth=truth)
        recorder.log_setup(description(dataset, config, args.ellipse_sigma), dataset, config.initial_pose)
        try:
            for index, ((step, state), (x_ref, P_ref)) in enumerate(zip(run.steps, verdict.reference)):
                recorder.log_step(index, step, state)
                log_difference(rec, state.x - x_ref, state.P - P_ref)
                stop.check()
        finally:
            recorder.finish()
        errors = landmark_errors(run.steps[-1][1], truth) if truth is not None and run.steps else None
        if errors is not None:
            recorder.log_evaluation(evaluation(errors))
    stop.check()
    out = sys.stderr if args.stdout else None
    say(summary(len(run.steps), written, errors), out)
    name = f"slamviz: student filter {args.filter}"
    if run.failure is not None:
        failure = run.failure
        say(f"{name}: {failure.function} failed at step {len(run.steps)} (line {run.failed_record_line}): "
            f"{failure.message}" + (f"\n{failure.details}" if failure.details else ""), out)
        return 1
    if verdict.departure is not None:
        say(f"{name}, compared with the reference in {verdict.mode} update mode (the closer of the two): "
            f"{verdict.departure.describe()}", out)
        return 1
    say(f"{name} follows the reference in {verdict.mode} update mode: no departure beyond "
        f"{TOLERANCE:g} (relative) over {len(run.steps)} steps", out)
    return 0
