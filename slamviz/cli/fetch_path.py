"""``slamviz fetch-path``: print where a named dataset's file is (generated into the user cache, or
installed by an optional extra)."""

from __future__ import annotations

import argparse

from slamviz.dataset.generated import GENERATED
from slamviz.dataset.named import EXTRA, NAMED, named_files
from slamviz.errors import SlamvizError


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    generated = ", ".join(GENERATED)
    made = "; ".join(f"{name}: {what}" for name, what in GENERATED.items())
    parser = sub.add_parser(
        "fetch-path",
        help=help,
        description=f"Print the path of a named dataset's file. {made}. {generated}: made by slamviz itself and "
        "written on first use into the user cache (~/.cache/slamviz; SLAMVIZ_CACHE or XDG_CACHE_HOME moves it); the others come with "
        f"optional packages ({EXTRA}). Every command that takes DATA also takes the name itself, e.g. "
        "'slamviz play course'.",
    )
    parser.add_argument("name", choices=NAMED, help="the dataset")
    parser.add_argument(
        "--truth", action="store_true", help=f"print its ground-truth landmarks file instead ({generated})"
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    if args.truth and args.name not in GENERATED:
        generated = ", ".join(GENERATED)
        raise SlamvizError(f"fetch-path: {args.name} has no truth file of its own (a log or Plaza carries it inside, "
                           f"iSAM and g2o files have none); --truth is for {generated}")
    path, truth = named_files(args.name)
    print(truth if args.truth else path)
    return 0
