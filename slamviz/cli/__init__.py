"""The ``slamviz`` command: one module per subcommand, user errors turned into exit codes here."""

from __future__ import annotations

import argparse
import os
import sys

from slamviz import __version__
from slamviz.cli import check as check_cmd
from slamviz.cli import compare as compare_cmd
from slamviz.cli import consistency as consistency_cmd
from slamviz.cli import eval as eval_cmd
from slamviz.cli import fetch_path as fetch_path_cmd
from slamviz.cli import play as play_cmd
from slamviz.cli import simulate as simulate_cmd
from slamviz.cli import snapshot as snapshot_cmd
from slamviz.cli import sweep as sweep_cmd
from slamviz.errors import SlamvizError

COMMANDS = (
    play_cmd, eval_cmd, check_cmd, sweep_cmd, simulate_cmd, consistency_cmd, compare_cmd, snapshot_cmd,
    fetch_path_cmd,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slamviz",
        description="See how 2D landmark EKF-SLAM thinks: run the filter on a data file of "
        "controls and range-bearing measurements, evaluate it, record every step for Rerun.",
    )
    parser.add_argument("--version", action="version", version=f"slamviz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv``, run the command; user errors print one line and give a non-zero exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except SlamvizError as exc:
        print(f"slamviz: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("slamviz: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (e.g. | head): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # keep the exit flush quiet
        return 141
