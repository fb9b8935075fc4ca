"""``slamviz eval``: run the filter over a data file and report the final map against truth."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from slamviz.cli.export_tum import add_tum_options, tum_sinks, write_tum
from slamviz.cli.options import add_filter_options, config_from_args, load_inputs
from slamviz.core.evaluation import LandmarkErrors, landmark_origins
from slamviz.core.filters import Associates, Filter, capability, filter_for, unplaced
from slamviz.core.models import family_of
from slamviz.core.records import Dataset
from slamviz.core.run import check_final_covariance
from slamviz.core.steps import State, Step
from slamviz.sinks import Sink, run_filter
from slamviz.sinks.console import Progress, covariance_text, errors_table, estimates_table, run_header, run_notes


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "eval",
        help=help,
        description="Run EKF-SLAM over DATA and print the final landmark estimates; with --truth "
        "also each landmark's Euclidean and Mahalanobis distance from its true position.",
    )
    add_filter_options(parser)
    parser.add_argument(
        "--print-cov",
        action="store_true",
        help="also print the covariance after initialisation and at the end (4 decimals)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object on stdout and nothing else"
    )
    add_tum_options(parser)
    parser.set_defaults(handler=main)


class InitialCovariance(Sink):
    """P after the initialisation, for ``--print-cov`` and the JSON."""

    def step(self, index: int, step: Step, state: State, last: bool) -> None:
        if index == 0:
            self.P = state.P.copy()


def main(args: argparse.Namespace) -> int:
    dataset = load_inputs(args)
    engine = filter_for(dataset, config_from_args(args, dataset))
    tum = tum_sinks(args, dataset, engine.config)
    initial = InitialCovariance()
    errors = run_filter(engine, dataset, [initial, *tum, Progress()])
    check_final_covariance(engine, dataset)  # the P reported must be a covariance
    initial_P = initial.P
    write_tum(tum, sys.stderr)
    if args.json:
        sys.stdout.write(json.dumps(_as_json(dataset, engine, initial_P, errors), allow_nan=False) + "\n")
        return 0
    print(run_header(dataset, engine.config))
    print(errors_table(errors) if errors is not None else estimates_table(engine))
    for note in run_notes(engine):
        print(note)
    if args.print_cov:
        print("\ncovariance after initialisation:")
        print(covariance_text(initial_P))
        print("\nfinal covariance:")
        print(covariance_text(engine.P))
    return 0


def _as_json(
    dataset: Dataset, engine: Filter, initial_P: np.ndarray, errors: LandmarkErrors | None
) -> dict[str, object]:
    """The report as JSON; ``sigmas`` null where the records carry their own noise (the filter's
    sigmas did not apply)."""
    config = engine.config
    out: dict[str, object] = {
        "k": dataset.k,
        "update": config.update,
        "init_cross_cov": config.init_cross_cov,
        "jacobians": config.jacobians,
        "sigmas": None if family_of(dataset).noise_from_records else config.sigmas.as_dict(),
        "landmark_ids": list(engine.landmark_ids),
        "unplaced": {str(j): n for j, n in sorted(unplaced(engine).items())},
        "final_state": engine.x.tolist(),
        "initial_covariance": initial_P.tolist(),
        "final_covariance": engine.P.tolist(),
    }
    if (associates := capability(engine, Associates)) is not None:
        out["association"] = associates.tally.as_dict()
    if errors is not None:
        origins = landmark_origins(engine)  # a filter that named its own landmarks
        out["landmarks"] = [
            {
                "index": j,
                "estimate": est.tolist(),
                "truth": true.tolist(),
                "euclidean": float(e),
                "mahalanobis": float(m),
                **({"true_index": origins[j]} if origins is not None else {}),
            }
            for j, est, true, e, m in zip(
                errors.ids, errors.estimates, errors.truth, errors.euclidean, errors.mahalanobis
            )
        ]
    return out
