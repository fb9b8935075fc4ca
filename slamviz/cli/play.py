"""``slamviz play``: run the filter and record every predict and update step for Rerun."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import rerun as rr

from slamviz.cli.options import add_filter_options, config_from_args, load_inputs, positive_float
from slamviz.console import Progress, say, summary
from slamviz.dataset import Dataset, Truth
from slamviz.engine import EkfSlam, FilterConfig
from slamviz.errors import SlamvizError
from slamviz.evaluation import LandmarkErrors, landmark_errors
from slamviz.recorder import Recorder, default_blueprint, world_bounds
from slamviz.recorder.documents import description, evaluation
from slamviz.recorder.output import open_recording
from slamviz.runner import run_steps

DEFAULT_FOLDER = Path("recordings")


class Stopped(SlamvizError):
    """SIGTERM or Ctrl-C arrived: stop, keep nothing half-written."""

    def __init__(self, signum: int) -> None:
        self.exit_code = 128 + signum
        super().__init__(f"stopped by {signal.Signals(signum).name}; no output written")


class StopRequests:
    """Record SIGTERM and SIGINT instead of raising inside whatever code runs when they arrive
    (Rerun turns exceptions raised inside its logging calls into warnings); ``check`` raises
    ``Stopped`` between steps."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self.signum: int | None = None

    def check(self) -> None:
        if self.signum is not None:
            raise Stopped(self.signum)

    def __enter__(self) -> StopRequests:
        self._previous = {s: signal.signal(s, self._note) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc_info: object) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def _note(self, signum: int, frame: object) -> None:
        self.signum = signum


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
    rr.script_add_args(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    dataset, truth = load_inputs(args)  # all parsing before anything is recorded
    config = config_from_args(args)
    blueprint = default_blueprint(
        world_bounds(dataset, config, truth), pose_truth=truth is not None and truth.poses is not None
    )
    default_path = DEFAULT_FOLDER / f"{Path(dataset.path).stem}.rrd"
    with StopRequests() as stop:
        with open_recording(args, blueprint, default_path) as (rec, written):
            errors = record(rec, dataset, config, truth, args.ellipse_sigma, stop)
            stop.check()
        stop.check()  # a signal during the final flush or verification
    say(summary(len(dataset.records) + 1, written, errors), sys.stderr if args.stdout else None)
    return 0


def record(
    rec: rr.RecordingStream,
    dataset: Dataset,
    config: FilterConfig,
    truth: Truth | None,
    ellipse_sigma: float,
    stop: StopRequests,
) -> LandmarkErrors | None:
    """Run the filter over ``dataset`` and log every step; the evaluation too when truth is known.

    ``stop.check()`` runs after every step, so a signal ends the run between steps."""
    recorder = Recorder(rec, ellipse_sigma=ellipse_sigma, truth=truth)
    recorder.log_setup(description(dataset, config, ellipse_sigma), dataset, config.initial_pose)
    engine = EkfSlam(config)
    with Progress(len(dataset.records) + 1) as bar:
        for index, step in enumerate(run_steps(engine, dataset)):
            recorder.log_step(index, step, engine)
            bar.update()
            stop.check()
    if truth is None:
        return None
    errors = landmark_errors(engine, truth)
    recorder.log_evaluation(evaluation(errors))
    return errors
