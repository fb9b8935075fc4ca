"""The ``slamviz`` command: one module per subcommand, user errors turned into exit codes here.

Only the chosen command's module is imported (``eval`` never loads Rerun); the others appear
in ``slamviz --help`` by their one-line help.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from slamviz import __version__
from slamviz.errors import SlamvizError

#: command -> (its module in slamviz.cli, its one-line help)
COMMANDS = {
    "play": ("play", "record every predict and update step for the Rerun viewer"),
    "eval": ("eval", "run the filter and print the final landmarks (with errors when truth is given)"),
    "check": ("check", "check a student's EKF-SLAM functions (warp2pi, init_landmarks, predict, update)"),
    "sweep": ("sweep", "a parameter study: runs with one filter setting changed at a time, side by side"),
    "simulate": ("simulate", "generate a data file with known ground truth"),
    "consistency": ("consistency", "Monte Carlo NEES / NIS of the filter on a simulated world, against their bands"),
    "compare": ("compare", "the EKF against the batch optimum of the same problem (needs slamviz[datasets])"),
    "snapshot": ("snapshot", "render a recording's stored layout (or one view) to a PNG"),
    "fetch-path": ("fetch_path", "print the path of a named dataset (victoria-park)"),
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the full options of the command ``argv`` names and a help line for the rest."""
    parser = argparse.ArgumentParser(
        prog="slamviz",
        description="See how 2D landmark EKF-SLAM thinks: run the filter on a data file of "
        "controls and range-bearing measurements, evaluate it, record every step for Rerun.",
    )
    parser.add_argument("--version", action="version", version=f"slamviz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = next((a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")), None)
    for name, (module, help) in COMMANDS.items():
        if name == chosen:
            importlib.import_module(f"slamviz.cli.{module}").add_parser(sub, help)
        else:
            sub.add_parser(name, help=help)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv``, run the command; user errors print one line and give a non-zero exit code."""
    args = build_parser(argv).parse_args(argv)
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
