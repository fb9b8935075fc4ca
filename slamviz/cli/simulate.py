"""``slamviz simulate``: write a simulated run (course format or slamviz log) from the models."""

from __future__ import annotations

import argparse
import os

import numpy as np

from slamviz.cli.options import add_sigma_options, sigmas_from_args
from slamviz.cli.values import (
    nonnegative_float,
    number_to,
    path,
    positive_float,
    probability,
    sigma_triple,
    whole_number_to,
)
from slamviz.dataset import format_truth
from slamviz.dataset.simulate import DEFAULT_SEED, FORMATS, SCENARIOS, Scenario, Sensor, simulation_text
from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import write_texts_atomic
from slamviz.sinks.stopping import StopRequests

CITY_RANGE = 10.0  # metres: the city's default sensor sees a street's trees, not the whole map

SCENARIO_HELP = (
    "course: the course's 6 landmarks and its 29-control loop; "
    "loop: a circle of radius 10 m in 36 steps a lap, once by default (more --steps, more laps), N landmarks (default 20) "
    "in a ring around it; random: N landmarks (default 30) in a 30 m box and a wandering path "
    "of 60 2-m steps by default; grid: N landmarks (default 200) on a 2.5 m grid, each moved by up to "
    "0.25 m, and such a path of 500 steps by default (for data association); city: streets on a 40 m grid "
    "with N trees (default 2000) along both sides every 5 m, a route round its blocks of 2000 controls by "
    "default (for scale: --step-length, --measure-every)"
)


#: Beyond these a simulation runs for minutes at gigabytes (the largest study here: 20,000 of each).
MAX_LANDMARKS, MAX_STEPS = 100_000, 1_000_000
MAX_STEP_LENGTH = 40.0  # metres per control: a city block's side


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """The world, the sensor and the injected noise (shared with ``consistency``)."""
    parser.add_argument("scenario", choices=SCENARIOS, help=SCENARIO_HELP)
    group = parser.add_argument_group("simulated world")
    group.add_argument("--landmarks", type=whole_number_to(MAX_LANDMARKS), metavar="N",
                       help=f"landmark count (every scenario but course, whose 6 are fixed; at most {MAX_LANDMARKS:,})")
    group.add_argument("--steps", type=whole_number_to(MAX_STEPS), metavar="N",
                       help=f"controls to drive (at most {MAX_STEPS:,})")
    group.add_argument(
        "--range", type=positive_float, metavar="R",
        help=f"the sensor sees landmarks up to R metres (default: any distance; city: {CITY_RANGE:g}, a street's trees)",
    )
    group.add_argument(
        "--fov", type=number_to(360.0), default=360.0, metavar="DEG",
        help="the sensor's field of view in degrees, centred on the heading (default 360)",
    )
    group.add_argument(
        "--detection-prob", type=probability, default=1.0, metavar="P",
        help="each landmark in view is detected with probability P (default 1: always)",
    )
    group.add_argument(
        "--sensor", choices=("range-bearing", "bearing"), default="range-bearing",
        help="what each observation measures: range and bearing (default), or the bearing alone, as a camera "
        "with no depth (bearing-only SLAM: a landmark enters the map once its rays meet at enough of an "
        "angle; written as a slamviz log)",
    )
    group.add_argument("--seed", type=int, default=DEFAULT_SEED, help="random seed (default %(default)s)")
    group.add_argument(
        "--step-length", type=number_to(MAX_STEP_LENGTH), default=2.0, metavar="M",
        help=f"city: metres driven per control (default %(default)s; at most {MAX_STEP_LENGTH:g}: a block is 40 m)",
    )
    group.add_argument(
        "--measure-every", type=whole_number_to(MAX_STEPS), default=1, metavar="N",
        help="city: a measurement after every N-th control (default %(default)s: after each)",
    )
    add_sigma_options(group, prefix="sim-", what="injected ")


def scenario_from_args(
    args: argparse.Namespace, start_sigmas: tuple[float, float, float] | None
) -> Scenario:
    return Scenario(
        name=args.scenario,
        landmarks=args.landmarks,
        steps=args.steps,
        sensor=Sensor(
            args.range or (CITY_RANGE if args.scenario == "city" else np.inf),
            np.radians(min(args.fov, 360.0)), args.detection_prob, getattr(args, "clutter", 0.0),
            bearing_only=args.sensor == "bearing",
        ),
        sigmas=sigmas_from_args(args, prefix="sim_"),
        seed=args.seed,
        start_sigmas=start_sigmas,
        hide_ids=getattr(args, "hide_ids", False),
        step_length=args.step_length,
        measure_every=args.measure_every,
    )


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "simulate",
        help=help,
        description="Simulate a run with the models of docs/model.md and write it in the course format "
        "(only when every landmark is seen at every update) or as a slamviz log (landmark ids per "
        "observation, true poses and landmarks, the settings). The same seed gives the same bytes.",
    )
    add_scenario_options(parser)
    parser.add_argument("-o", "--output", required=True, type=path, metavar="FILE", help="data file to write")
    parser.add_argument(
        "--format", choices=FORMATS,
        help="course or log (the slamviz log format: docs/datasets.md); default: course when every "
        "landmark is seen at every update (what that format holds), else log",
    )
    parser.add_argument(
        "--truth-out", type=path, metavar="FILE", help="also write the true landmarks, one 'x y' per line"
    )
    parser.add_argument(
        "--hide-ids", action="store_true",
        help="write each measurement as a scan: its returns without landmark ids, in random order, the "
        "true landmark of each (or 'clutter') kept on a 'sources' line for scoring (needs --format log)",
    )
    parser.add_argument(
        "--clutter", type=nonnegative_float, default=0.0, metavar="RATE",
        help="false returns per scan, Poisson with mean RATE, uniform over the sensor's range and field "
        "of view (needs --hide-ids and --range)",
    )
    parser.add_argument(
        "--start-sigmas", type=sigma_triple, metavar="SX,SY,STHETA",
        help="draw the true start from N(0, diag(SX, SY, STHETA)^2) instead of starting exactly at "
        "0: the filter's prior (--pose-sigmas) says how uncertain its start is, and a fair NEES "
        "needs a truth drawn from it",
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    if args.truth_out and os.path.realpath(args.truth_out) == os.path.realpath(args.output):
        raise SlamvizError(
            f"simulate: -o and --truth-out name one file ({args.output}): the truth would replace the data"
        )
    try:
        scenario = scenario_from_args(args, args.start_sigmas)
        sim = scenario.run()
        texts = {args.output: simulation_text(sim, scenario, args.format)}
    except ValueError as exc:
        raise SlamvizError(f"simulate: {exc}") from None
    if args.truth_out:
        texts[args.truth_out] = format_truth(sim.truth.positions(sorted(sim.truth.landmarks)))
    with StopRequests():  # SIGTERM while writing: the temporary files removed, nothing written
        write_texts_atomic(texts)
    return 0
