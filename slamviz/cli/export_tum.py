"""``slamviz export-tum``: run the filter and write its trajectories as TUM files for evo; and the
``--tum-out`` options ``play`` and ``eval`` share."""

from __future__ import annotations

import argparse
from typing import TextIO

from slamviz.cli.options import add_filter_options, config_from_args, load_inputs
from slamviz.cli.values import path
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.models import models_for
from slamviz.core.records import Dataset
from slamviz.errors import SlamvizError
from slamviz.sinks import run_filter
from slamviz.sinks.console import status
from slamviz.sinks.stopping import StopRequests
from slamviz.sinks.tum import TumTrajectories, check_folder

FILES_HELP = (
    "estimate.tum (after the initialisation and each update), truth.tum (where the data know the true "
    "poses: simulated logs) and dead_reckoning.tum, as 't x y z qx qy qz qw' lines with t the step index"
)


def add_every_step_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--tum-every-step", action="store_true",
        help="take the poses after every step (each predict too), not only after each update",
    )


def add_tum_options(parser: argparse.ArgumentParser) -> None:
    """--tum-out DIR and --tum-every-step, for the commands that run the filter."""
    parser.add_argument("--tum-out", type=path, metavar="DIR", help=f"also write the trajectories for evo into DIR: {FILES_HELP}")
    add_every_step_option(parser)


def tum_sinks(args: argparse.Namespace, dataset: Dataset, config: FilterConfig) -> list[TumTrajectories]:
    """The sink ``--tum-out`` asks for (none without it); its folder checked before any work."""
    if args.tum_out is None:
        if getattr(args, "tum_every_step", False):
            raise SlamvizError("--tum-every-step says which poses --tum-out writes: give --tum-out DIR too")
        return []
    models = models_for(dataset, config.sigmas)
    return [TumTrajectories(check_folder(args.tum_out), models, config.initial_pose, args.tum_every_step)]


def write_tum(sinks: list[TumTrajectories], out: TextIO | None = None) -> None:
    """Write each sink's files (after the run and any recording are complete) and say where."""
    for sink in sinks:
        status(f"slamviz: wrote {', '.join(str(p) for p in sink.write())}", out)


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "export-tum",
        help=help,
        description=f"Run EKF-SLAM over DATA and write into DIR {FILES_HELP}. "
        "Read them with evo: 'evo_ape tum DIR/truth.tum DIR/estimate.tum'.",
    )
    add_filter_options(parser)
    parser.add_argument("-o", "--output", dest="tum_out", required=True, type=path, metavar="DIR", help="the folder to write")
    add_every_step_option(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    dataset = load_inputs(args)
    config = config_from_args(args, dataset)
    sinks = tum_sinks(args, dataset, config)
    with StopRequests() as stop:
        run_filter(filter_for(dataset, config), dataset, [*sinks, stop])
        write_tum(sinks)
    return 0
