"""``slamviz snapshot``: PNGs of a recording, rendered by the real Rerun viewer."""

from __future__ import annotations

import argparse

from slamviz.cli.values import path, whole_number
from slamviz.errors import SlamvizError
from slamviz.sinks.console import status
from slamviz.sinks.stopping import StopRequests


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "snapshot",
        help=help,
        description="Open REC.rrd in a headless Rerun viewer, pause at a time (default: the last "
        "of the recording's main timeline: step for play, pose for compare) and save a PNG of the "
        "stored layout, or of each --view shown on its own (a view in a tab that is not showing "
        "too). Needs a Vulkan driver; on Debian a CPU one comes with: apt-get install libvulkan1 "
        "mesa-vulkan-drivers. For a write-up's set of figures in one go, see `slamviz figures`.",
    )
    parser.add_argument("recording", metavar="REC.rrd", type=path, help="a recording made by slamviz")
    parser.add_argument(
        "-o", "--output", required=True, type=path, metavar="OUT",
        help="the PNG to write; with several --view's, a folder that gets one <view-name>.png each",
    )
    parser.add_argument(
        "--view", action="append", default=[], metavar="NAME",
        help="a view to show alone: its name, any case, or the start of one name (History, P, "
        "Correlation, NIS, Evaluation, ...); an exact name wins over a prefix. Repeat for several",
    )
    parser.add_argument("--timeline", metavar="NAME", help="the timeline of --time: step, t, substep, pose, ... (default: the main one)")
    parser.add_argument("--time", type=whole_number, metavar="T", help="the time on --timeline (default: its last)")
    parser.add_argument("--step", type=whole_number, metavar="N", help="the same as --timeline step --time N")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    from slamviz.sinks.rerun.snapshot import snapshot

    timeline, at = args.timeline, args.time
    if args.step is not None:
        if at is not None or timeline not in (None, "step"):
            raise SlamvizError("snapshot: --step N is --timeline step --time N; give one or the other")
        timeline, at = "step", args.step
    with StopRequests():  # SIGTERM as Ctrl-C: the viewer closed, nothing written
        lines = snapshot(args.recording, args.output, views=args.view, timeline=timeline, at=at)
    for line in lines:
        status(f"slamviz: wrote {line}")
    return 0
