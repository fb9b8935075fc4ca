"""``slamviz snapshot``: a PNG of a recording, rendered by the real Rerun viewer."""

from __future__ import annotations

import argparse
from pathlib import Path

from slamviz.sinks.console import say


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "snapshot",
        help=help,
        description="Open REC.rrd in a headless Rerun viewer with its stored blueprint, go to "
        "--step, and save a screenshot of the whole layout or of one --view. Needs a Vulkan "
        "driver; on Debian a CPU one comes with: apt-get install libvulkan1 mesa-vulkan-drivers.",
    )
    parser.add_argument("recording", metavar="REC.rrd", type=Path, help="a recording made by play")
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="FIG.png")
    parser.add_argument("--step", type=int, metavar="N", help="the step to show (default: the last)")
    parser.add_argument(
        "--view",
        metavar="NAME",
        help="only this view (a prefix of its name, e.g. History, Current, P, Evaluation)",
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    from slamviz.sinks.rerun.snapshot import snapshot

    shown = snapshot(args.recording, args.output, step=args.step, view=args.view)
    say(f"slamviz: wrote {args.output} ({shown})")
    return 0
