"""``slamviz figures``: a write-up's figures from a recording, in one viewer session."""

from __future__ import annotations

import argparse

from slamviz.cli.values import path
from slamviz.sinks.console import Progress, status
from slamviz.sinks.stopping import StopRequests


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "figures",
        help=help,
        description="Render every figure of REC.rrd into DIR, each a PNG under its title, in one "
        "headless viewer session: for a play recording the history at the last step (the course's "
        "Figures 1-2), P and the correlations initial and final, the pose sigmas, NIS, NEES and "
        "the pose errors where there is truth, the evaluation table, and with --substeps the first "
        "update's corrections one per panel; for a sweep one PNG per "
        "parameter with its runs side by side (Figures 3-7), the variance plot and the table; for "
        "consistency and compare their plots, maps and tables. Needs a Vulkan driver; on Debian "
        "a CPU one comes with: apt-get install libvulkan1 mesa-vulkan-drivers.",
    )
    parser.add_argument("recording", metavar="REC.rrd", type=path, help="a recording made by slamviz")
    parser.add_argument("-o", "--output", required=True, type=path, metavar="DIR", help="the folder to write them to")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    from slamviz.sinks.rerun.figures import figures

    with StopRequests(), Progress(what="figures") as bar:  # SIGTERM as Ctrl-C: the viewers closed, nothing written
        lines = figures(args.recording, args.output, bar)
    for line in lines:
        status(f"slamviz: wrote {line}")
    return 0
