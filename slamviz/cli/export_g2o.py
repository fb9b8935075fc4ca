"""``slamviz export-g2o``: write a relative-pose data file (iSAM, g2o) as a 2D g2o graph."""

from __future__ import annotations

import argparse

from slamviz.cli.options import add_data_options, load_inputs
from slamviz.cli.values import path
from slamviz.dataset.g2o import format_g2o
from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import write_texts_atomic
from slamviz.sinks.stopping import StopRequests


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "export-g2o",
        help=help,
        description="Write DATA (an iSAM or g2o file, or a named dataset such as victoria-park) as a 2D g2o "
        "file: VERTEX_SE2 (dead reckoning) and VERTEX_XY (first sightings) as the initial guesses, then in "
        "time order EDGE_SE2 per odometry line and EDGE_SE2_XY per sighting, with information matrices. "
        "gtsam's readG2o reads its poses and odometry; slamviz reads all of it back. Course data, "
        "bearing-only and range-only logs are refused: g2o has no bearing or range edge and its "
        "EDGE_SE2 is not a drive-then-turn control's noise, so it could hold only a linearisation "
        "of their problem; 'slamviz compare' solves their own factor graph.",
    )
    add_data_options(parser)
    parser.add_argument("-o", "--output", required=True, type=path, metavar="FILE", help="the g2o file to write")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    dataset = load_inputs(args)
    try:
        text = format_g2o(dataset)
    except ValueError as exc:
        raise SlamvizError(f"export-g2o: {dataset.path}: {exc}") from None
    with StopRequests():  # SIGTERM while writing: the temporary file removed, nothing written
        write_texts_atomic({args.output: text})
    return 0
