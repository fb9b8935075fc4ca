"""``slamviz play``: run the filter and record every predict and update step for Rerun."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import numpy as np
import rerun as rr

from slamviz.cli.options import add_filter_options, config_from_args, load_inputs, positive_float
from slamviz.console import Progress, say, summary
from slamviz.dataset import Dataset
from slamviz.engine import EkfSlam, FilterConfig
from slamviz.errors import SlamvizError
from slamviz.evaluation import LandmarkErrors, landmark_errors
from slamviz.recorder import Recorder, default_blueprint, world_bounds
from slamviz.recorder.documents import description
from slamviz.recorder.output import (
    APPLICATION_ID,
    display_available,
    new_stream,
    recording_file,
    rerun_command,
)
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
    blueprint = default_blueprint(world_bounds(dataset, config, truth))
    chosen = [flag for flag in ("save", "connect", "serve", "stdout") if getattr(args, flag)]
    if len(chosen) > 1:
        raise SlamvizError(f"play: choose one sink, not {' and '.join('--' + c for c in chosen)}")
    save_to = args.save
    if not chosen and (args.headless or not display_available()):
        save_to = str(DEFAULT_FOLDER / f"{Path(dataset.path).stem}.rrd")
    with StopRequests() as stop:
        if save_to:
            with recording_file(save_to, blueprint) as rec:
                errors = record(rec, dataset, config, truth, args.ellipse_sigma, stop)
                stop.check()
            stop.check()  # a signal during the final flush or verification
            say(summary(len(dataset.records) + 1, save_to, errors))
            return 0
        if chosen:
            rec = rr.script_setup(args, APPLICATION_ID, default_blueprint=blueprint)
        else:
            rec = new_stream()
            rr.spawn(recording=rec, default_blueprint=blueprint, executable_path=rerun_command()[0])
        errors = record(rec, dataset, config, truth, args.ellipse_sigma, stop)
        rr.script_teardown(args)
        rec.disconnect()
        say(summary(len(dataset.records) + 1, None, errors), sys.stderr if args.stdout else None)
        return 0


def record(
    rec: rr.RecordingStream,
    dataset: Dataset,
    config: FilterConfig,
    truth: np.ndarray | None,
    ellipse_sigma: float,
    stop: StopRequests,
) -> LandmarkErrors | None:
    """Run the filter over ``dataset`` and log every step; the evaluation too when truth is known.

    ``stop.check()`` runs after every step, so a signal ends the run between steps."""
    recorder = Recorder(rec, ellipse_sigma=ellipse_sigma)
    recorder.log_setup(description(dataset, config, ellipse_sigma), truth)
    engine = EkfSlam(config)
    with Progress(len(dataset.records) + 1) as bar:
        for index, step in enumerate(run_steps(engine, dataset)):
            recorder.log_step(index, step, engine)
            bar.update()
            stop.check()
    if truth is None:
        return None
    errors = landmark_errors(engine.landmark_means(), engine.landmark_covariances(), truth)
    recorder.log_evaluation(errors)
    return errors
