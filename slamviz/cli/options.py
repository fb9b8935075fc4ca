"""Options shared by the commands that run the filter: noise sigmas, modes, ground truth."""

from __future__ import annotations

import argparse
from dataclasses import fields

import numpy as np

from slamviz.dataset import Dataset, Truth, load, parse_truth
from slamviz.datasets import NAMED, dataset_path, is_named
from slamviz.engine import CROSS_COV_MODES, UPDATE_MODES, FilterConfig, Sigmas
from slamviz.errors import SlamvizError
from slamviz.filter_models import ORIGIN_SIGMAS, RELATIVE_POSE_FORMATS

SIGMA_HELP = {
    "sigma_x": "motion noise along the heading, robot frame (m)",
    "sigma_y": "motion noise across the heading, robot frame (m)",
    "sigma_alpha": "motion noise of the turn (rad)",
    "sigma_beta": "sensor bearing noise (rad)",
    "sigma_r": "sensor range noise (m)",
}


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, found {text!r}")
    return value


def add_study_outputs(parser: argparse.ArgumentParser) -> None:
    """Worker processes, --json and Rerun's sink flags, for the commands that run many filters."""
    import rerun as rr

    parser.add_argument("--workers", type=positive_int, metavar="W", help="processes (default: one per core)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    rr.script_add_args(parser)


def check_study_outputs(args: argparse.Namespace, command: str) -> None:
    """--json and --stdout cannot share stdout; say so before any run starts."""
    if args.json and args.stdout:
        raise SlamvizError(f"{command}: --json and --stdout would share stdout; choose one")


def add_sigma_options(parser: argparse.ArgumentParser, prefix: str = "", what: str = "") -> None:
    """``--{prefix}sigma-x`` ... ``--{prefix}sigma-r``, defaulting to the course's values."""
    defaults = Sigmas()
    for f in fields(Sigmas):
        flag = f"--{prefix}{f.name.replace('_', '-')}"
        parser.add_argument(
            flag,
            dest=f"{prefix.replace('-', '_')}{f.name}",
            type=positive_float,
            default=getattr(defaults, f.name),
            metavar="S",
            help=f"{what}{SIGMA_HELP[f.name]} (default %(default)s)",
        )


def sigmas_from_args(args: argparse.Namespace, prefix: str = "") -> Sigmas:
    return Sigmas(**{f.name: getattr(args, f"{prefix}{f.name}") for f in fields(Sigmas)})


def add_filter_options(parser: argparse.ArgumentParser) -> None:
    """The data file, ground truth and every filter setting."""
    add_data_options(parser)
    add_filter_settings(parser)


def add_data_options(parser: argparse.ArgumentParser) -> None:
    """The data file and its ground truth."""
    parser.add_argument(
        "data",
        metavar="DATA",
        help="data file: the course format, a slamviz log or an iSAM file (told by its first line); "
        f"or a named dataset: {', '.join(NAMED)} (see 'slamviz fetch-path')",
    )
    parser.add_argument(
        "--truth",
        metavar="T",
        help="ground-truth landmarks: a file of 'x y' lines in measurement order, "
        "or inline as \"3,6;3,12;7,8;7,14;11,6;11,12\"",
    )


def add_filter_settings(parser: argparse.ArgumentParser) -> None:
    """Update mode, initial cross-covariance and the filter's noise sigmas."""
    group = parser.add_argument_group("filter")
    group.add_argument(
        "--update",
        choices=UPDATE_MODES,
        default="sequential",
        help="sequential: landmarks one after the other, re-linearising in between (default); "
        "batch: one stacked update per measurement line",
    )
    group.add_argument(
        "--init-cross-cov",
        choices=CROSS_COV_MODES,
        default="zero",
        help="initial pose-landmark and landmark-landmark covariance: zero, as the course run "
        "(default), or the exact first-order terms",
    )
    add_sigma_options(group, what="course model: ")
    group.add_argument(
        "--pose-sigmas",
        type=sigma_triple,
        metavar="SX,SY,STHETA",
        help="the initial pose's sigmas (default 0.02,0.02,0.1, the course's; for iSAM files, whose "
        "first pose is the map's origin, 0.001,0.001,0.001)",
    )


def sigma_triple(text: str) -> tuple[float, float, float]:
    """An argparse type: three positive numbers separated by commas."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers SX,SY,STHETA, found {text!r}")
    x, y, theta = (positive_float(p) for p in parts)
    return x, y, theta


def config_from_args(args: argparse.Namespace, dataset: Dataset | None = None) -> FilterConfig:
    """The filter settings of the command line; the initial pose's sigmas default by ``dataset``."""
    return FilterConfig(
        sigmas=sigmas_from_args(args),
        initial_pose_sigmas=args.pose_sigmas or default_pose_sigmas(dataset),
        update=args.update,
        init_cross_cov=args.init_cross_cov,
    )


def default_pose_sigmas(dataset: Dataset | None) -> tuple[float, float, float]:
    """The course's (MODEL.md "State"), or ``ORIGIN_SIGMAS`` for data whose first pose is the origin."""
    if dataset is not None and dataset.format in RELATIVE_POSE_FORMATS:
        return ORIGIN_SIGMAS
    return FilterConfig().initial_pose_sigmas


def load_inputs(args: argparse.Namespace) -> tuple[Dataset, Truth | None]:
    """Parse the data file and its truth: ``--truth`` (whose size must match the data's k) for
    the course format, the log's own for a slamviz log; DATA may name a shipped dataset."""
    dataset = load(dataset_path(args.data) if is_named(args.data) else args.data)
    if args.truth is None:
        return dataset, dataset.truth
    if dataset.format == "log":
        raise SlamvizError(f"{dataset.path}: a slamviz log carries its own truth; --truth is for course-format files")
    if dataset.format in RELATIVE_POSE_FORMATS:
        raise SlamvizError(f"{dataset.path}: --truth lists landmarks in measurement order, which iSAM files do not have")
    return dataset, parse_truth(args.truth, dataset.k)
