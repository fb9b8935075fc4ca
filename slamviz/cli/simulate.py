"""``slamviz simulate``: write a simulated data file (and its truth) from the models."""

from __future__ import annotations

import argparse

from slamviz.atomic import write_text_atomic
from slamviz.cli.options import add_sigma_options, sigmas_from_args
from slamviz.dataset import format_course, format_truth
from slamviz.simulate import DEFAULT_SEED, simulate_course

SCENARIOS = ("course",)


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "simulate",
        help="generate a data file with known ground truth",
        description="Simulate a run with the models of MODEL.md and write it in the course "
        "format. Scenario 'course': the course's 6 landmarks and its 29-control loop, every "
        "landmark measured after every control. The same seed gives the same bytes.",
    )
    parser.add_argument("scenario", choices=SCENARIOS, help="the world and path to simulate")
    parser.add_argument("-o", "--output", required=True, metavar="FILE", help="data file to write")
    parser.add_argument(
        "--truth-out", metavar="FILE", help="also write the true landmarks, one 'x y' per line"
    )
    parser.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help="random seed (default %(default)s)"
    )
    add_sigma_options(parser, prefix="sim-", what="injected ")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    sim = simulate_course(sigmas_from_args(args, prefix="sim_"), seed=args.seed)
    write_text_atomic(args.output, format_course(sim.first, sim.records))
    if args.truth_out:
        write_text_atomic(args.truth_out, format_truth(sim.landmarks))
    return 0
