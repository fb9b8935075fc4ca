"""Options shared by the commands that run the filter: noise sigmas, modes, ground truth."""

from __future__ import annotations

import argparse
import logging
import time
from dataclasses import fields
from typing import TYPE_CHECKING

from slamviz.cli.values import (
    interpreter,
    ip_address,
    names_from,
    open_probability,
    positive_float,
    port_number,
    positive_int,
    sigma_triple,
    whole_number,
    whole_number_to,
)
from slamviz.core.association import METHODS, AssociationConfig
from slamviz.core.filters import CROSS_COV_MODES, FORMS, JACOBIANS, UPDATE_MODES, FilterConfig, Forgetting, Region
from slamviz.core.models import family_of
from slamviz.core.models.course import Sigmas
from slamviz.core.records import Dataset
from slamviz.dataset import load
from slamviz.dataset.named import NAMED
from slamviz.errors import SlamvizError
from slamviz.studies.pool import LOCAL, Executor, executor_for

if TYPE_CHECKING:
    from slamviz.sinks.rerun.output import Target

LOG = logging.getLogger(__name__)  # -v: how long the data took to read

SIGMA_HELP = {
    "sigma_x": "motion noise along the heading, robot frame (m)",
    "sigma_y": "motion noise across the heading, robot frame (m)",
    "sigma_alpha": "motion noise of the turn (rad)",
    "sigma_beta": "sensor bearing noise (rad)",
    "sigma_r": "sensor range noise (m)",
}


def add_sink_flags(parser: argparse.ArgumentParser) -> None:
    """Rerun's own sink flags (``rr.script_add_args``: --save, --connect, --url, --serve,
    --stdout, --headless) and --bind for --serve; ``target_from_args`` reads them."""
    import rerun as rr

    rr.script_add_args(parser)
    parser.add_argument(
        "--bind",
        type=ip_address,
        metavar="ADDR",
        help="with --serve: the address to serve on (default 127.0.0.1, this machine only; "
        "0.0.0.0 opens the recording to the whole network)",
    )
    parser.add_argument(
        "--port",
        type=port_number,
        metavar="N",
        help="with --serve: the web viewer's port N, and the recording's gRPC server on N+1 "
        "(default: Rerun's 9090 and 9876); another N serves beside a run that holds those",
    )


def target_from_args(args: argparse.Namespace) -> Target:
    """Where the recording goes, as the sink flags say."""
    from slamviz.sinks.rerun.output import Target
    from slamviz.sinks.rerun.serve import LOCAL

    if args.save == "":  # --save "$OUT" with OUT unset: not the default path, which --save omitted means
        raise SlamvizError("--save: expected a path, found ''")
    for flag, given in (("--bind ADDR", args.bind), ("--port N", args.port)):
        if given and not args.serve:
            raise SlamvizError(f"{flag} says where --serve listens; add --serve or drop {flag.split()[0]}")
    return Target(args.save, args.connect, args.url, args.serve, args.stdout, args.headless, args.bind or LOCAL,
                  args.port)


def check_substeps(args: argparse.Namespace, config: FilterConfig) -> None:
    """``play --substeps`` ticks the sequential update's corrections: refused with a batch update."""
    if args.substeps and config.update != "sequential":
        raise SlamvizError("play: --substeps shows the sequential update landmark by landmark; drop --update batch")


def add_study_outputs(parser: argparse.ArgumentParser) -> None:
    """Worker processes, --json and Rerun's sink flags, for the commands that run many filters."""
    add_executor_options(parser, "processes (default: one per core)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_sink_flags(parser)


MAX_WORKERS = 1024  # processes or tasks at once: beyond, a machine runs out of processes first


def add_python_option(parser: argparse.ArgumentParser) -> None:
    """--python: the interpreter a student's code runs under (a course's own environment)."""
    parser.add_argument(
        "--python", type=interpreter, metavar="PYTHON",
        help="run the student's code under this Python (a path, or a name on PATH), e.g. a venv with "
        "the course's pinned numpy 1.x: it needs numpy and what the students import, nothing of "
        "slamviz's (default: slamviz's own Python)",
    )


def add_executor_options(parser: argparse.ArgumentParser, workers_help: str) -> None:
    """--workers and --executor (where the runs execute)."""
    parser.add_argument("--workers", type=whole_number_to(MAX_WORKERS), metavar="W", help=workers_help)
    parser.add_argument(
        "--executor",
        type=executor_arg,
        default=LOCAL,
        metavar="E",
        help="where the runs execute: local worker processes (default), dask://HOST:PORT (a Dask "
        "distributed scheduler) or ray://HOST:PORT (a Ray cluster's client server); the workers there "
        "need slamviz installed, and here the clients: pip install 'dask[distributed]' 'ray[client]'",
    )


def executor_arg(text: str) -> Executor:
    """An argparse type: ``executor_for`` with its error as argparse's."""
    try:
        return executor_for(text)
    except SlamvizError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--executor: ")) from None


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
        help="data file: the course format, a slamviz log, an iSAM or a 2D g2o file (told by its first line); "
        f"or a named dataset: {', '.join(NAMED)} (see 'slamviz fetch-path')",
    )
    parser.add_argument(
        "--truth",
        metavar="T",
        help="ground-truth landmarks: a file of 'x y' lines in measurement order, "
        "or inline as \"3,6;3,12;7,8;7,14;11,6;11,12\"",
    )


def add_filter_settings(parser: argparse.ArgumentParser, side_by_side: bool = False) -> None:
    """Update mode, initial cross-covariance, where the Jacobians are evaluated (several at once,
    ``side_by_side``, for a study that runs each) and the filter's noise sigmas."""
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
        help="initial pose-landmark and landmark-landmark covariance: zero, as the course run "
        "(default), or the exact first-order terms (the default with any --jacobians but current: "
        "landmarks uncorrelated with the pose's heading are inconsistent whatever the Jacobians); a "
        "bearing-only landmark's first ray always enters exact (docs/models.md)",
    )
    group.add_argument(
        "--jacobians",
        type=names_from(JACOBIANS, None if side_by_side else 1),
        default=("current",),
        metavar="WHERE" + (",..." if side_by_side else ""),
        help="where the motion and measurement Jacobians are evaluated: current, the latest estimate (the "
        "plain EKF, default); first-estimate, each state's first estimate (FEJ-EKF); observability-constrained, "
        "the latest estimate projected to keep the unobservable directions (OC-EKF); ideal, the true state "
        "(data with a true trajectory and ids: simulated logs, Plaza), the ceiling of any choice"
        + ("; several, separated by commas, run side by side on the same draws" if side_by_side else ""),
    )
    add_association_options(parser)
    add_scale_options(parser)
    add_sigma_options(group, what="course model: ")
    group.add_argument(
        "--pose-sigmas",
        type=sigma_triple,
        metavar="SX,SY,STHETA",
        help="the initial pose's sigmas (default 0.02,0.02,0.1, the course's; for iSAM files, whose "
        "first pose is the map's origin, 0.001,0.001,0.001)",
    )


def add_association_options(parser: argparse.ArgumentParser) -> None:
    """How returns are paired with landmarks (``AssociationConfig``)."""
    defaults = AssociationConfig()
    group = parser.add_argument_group("data association")
    group.add_argument(
        "--association", choices=METHODS, default=defaults.method,
        help="which landmark each return observes: known (the data's ids), nn (nearest compatible "
        "landmark), jcbb (joint compatibility branch and bound); auto (default): known where the data "
        "carries ids, jcbb for scans. nn and jcbb on data with ids ignore them and score against them",
    )
    group.add_argument(
        "--gate", type=open_probability, default=defaults.gate, metavar="P",
        help="a pairing must pass the chi-square test of probability P on its innovation's Mahalanobis "
        "distance (default %(default)s: chi2_2 = 9.21); jcbb tests the scan's pairings jointly too",
    )
    group.add_argument(
        "--new-landmark-gate", type=open_probability, default=defaults.new_landmark_gate, metavar="P",
        help="an unpaired return starts a landmark only if it is beyond this chi-square gate of every "
        "landmark (default %(default)s: chi2_2 = 18.4); between the gates it is discarded",
    )
    group.add_argument(
        "--confirm", type=whole_number, default=defaults.confirm, metavar="N",
        help="against clutter: a new landmark is tentative until paired in N later scans, and dropped "
        "(marginalised out) at the first scan that does not pair it (default %(default)s; 0: none). On a "
        "200-landmark world with 2 clutter returns per scan, 0 mapped 336 landmarks, 1 mapped 198; "
        "without clutter 1 loses nothing (200 of 200). Known ids never need it",
    )
    group.add_argument(
        "--jcbb-budget", type=positive_int, default=defaults.budget, metavar="NODES",
        help="JCBB's search nodes per scan; a scan that needs more falls back to nn, which the log says "
        "(default %(default)s)",
    )


def add_scale_options(parser: argparse.ArgumentParser) -> None:
    """The compressed form, its region, and forgetting (``FilterConfig.form``, ``region``, ``forgetting``)."""
    region = Region()
    group = parser.add_argument_group("scale")
    group.add_argument(
        "--form", choices=FORMS, default="full",
        help="full: every update downdates all of P, O(n^2) per step (default); compressed: only the region "
        "around the robot, with one global update of the rest when the robot leaves it (Guivant & Nebot): "
        "the same x and P, cheaper where the region is small against the map; joseph: the full form with P "
        "written as (I - K H) P (I - K H)^T + K Q K^T, PSD for any gain, O(n^2 m) more per update (for teaching the two forms)",
    )
    group.add_argument(
        "--region-radius", type=positive_float, default=region.radius, metavar="M",
        help="compressed: the region holds the landmarks within M metres of the robot when it is made "
        "(default %(default)s: a 10 m sensor's range plus --region-leave; each global update costs about "
        "n_A n_B^2, so a smaller region pays)",
    )
    group.add_argument(
        "--region-leave", type=positive_float, default=region.leave, metavar="M",
        help="compressed: a new region is made when the robot is M metres from the last one's centre "
        "(default %(default)s, 0.9 ranges); keep M plus the sensor's range within the radius",
    )
    group.add_argument(
        "--forget-beyond", type=positive_float, metavar="M",
        help="remove landmarks farther than M metres from the robot from the state (their exact marginal; "
        "seen again, a landmark is a new one)",
    )
    group.add_argument(
        "--max-landmarks", type=positive_int, metavar="N",
        help="keep at most N landmarks in the state, forgetting the least recently seen (then the farthest) "
        "down to 90%% of N when there are more: bounded memory and time per step",
    )


def config_from_args(args: argparse.Namespace, dataset: Dataset | None = None) -> FilterConfig:
    """The filter settings of the command line; the initial pose's sigmas default to those of
    ``dataset``'s model family (the course's without a dataset)."""
    default = family_of(dataset).pose_sigmas if dataset is not None else FilterConfig().initial_pose_sigmas
    return FilterConfig(
        sigmas=sigmas_from_args(args),
        initial_pose_sigmas=args.pose_sigmas or default,
        update=args.update,
        init_cross_cov=args.init_cross_cov or default_cross_cov(args.jacobians),
        association=association_from_args(args),
        form=args.form,
        region=Region(args.region_radius, args.region_leave),
        forgetting=Forgetting(args.forget_beyond, args.max_landmarks),
        jacobians=args.jacobians[0],
    )


def default_cross_cov(jacobians: tuple[str, ...] | list[str]) -> str:
    """--init-cross-cov when not given: the course's zero, or exact once a consistent choice of
    Jacobians runs (every choice of the run then shares it, so that they differ in one thing)."""
    return "zero" if set(jacobians) <= {"current"} else "exact"


def association_from_args(args: argparse.Namespace) -> AssociationConfig:
    try:
        return AssociationConfig(args.association, args.gate, args.new_landmark_gate, args.confirm, args.jcbb_budget)
    except ValueError as exc:
        raise SlamvizError(str(exc)) from None


def load_inputs(args: argparse.Namespace) -> Dataset:
    """Parse the data file (or named dataset) and its truth, all before any work is done."""
    began = time.perf_counter()
    dataset = load(args.data, args.truth)
    LOG.info("read %s: %d records in %.2f s", dataset.path, len(dataset.records) + 1, time.perf_counter() - began)
    return dataset
