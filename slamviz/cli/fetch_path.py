"""``slamviz fetch-path``: print where a named dataset's file is, installed by an optional extra."""

from __future__ import annotations

import argparse

from slamviz.dataset.named import EXTRA, NAMED, dataset_path


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "fetch-path",
        help=help,
        description="Print the path of a named dataset's file. The datasets come with optional "
        f"packages ({EXTRA}); every command that takes DATA also takes the name itself, e.g. "
        "'slamviz play victoria-park'.",
    )
    parser.add_argument("name", choices=sorted(NAMED), help="the dataset")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    print(dataset_path(args.name))
    return 0
