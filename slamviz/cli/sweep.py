"""``slamviz sweep``: one setting changed at a time, every run side by side in one recording."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from slamviz.cli import options
from slamviz.cli.values import positive_float
from slamviz.core.models import family_of
from slamviz.core.records import Dataset, Truth
from slamviz.errors import SlamvizError
from slamviz.sinks.console import Progress, say, status
from slamviz.sinks.rerun.blueprint import world_bounds
from slamviz.sinks.rerun.output import write_recording
from slamviz.sinks.rerun.sweep import log_sweep, shared_bounds, sweep_blueprint
from slamviz.studies.sweep import PARAMETERS, SIGMA_NAMES, RunResult, parse_param, plan, run_all, sigma_study


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "sweep",
        help=help,
        description="Filter DATA once per value of each --param (one parameter changed at a time, "
        "the rest as the other options say), or with --study sigmas each of the five noise sigmas "
        "at 0.1x, 1x and 10x (15 runs). Runs execute in parallel processes. One recording holds "
        "every run under runs/<name>/ with play's entities, a grid of history views per "
        f"parameter and a comparison table, which is also printed. Parameters: {', '.join(PARAMETERS)}.",
    )
    options.add_filter_options(parser)
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--param", action="append", metavar="NAME=V1,V2,...", help="a parameter and its values (repeatable)")
    what.add_argument("--study", choices=("sigmas",), help="sigmas: each sigma at 0.1x, 1x, 10x")
    parser.add_argument("--ellipse-sigma", type=positive_float, default=3.0, metavar="N", help="N-sigma ellipses (default 3)")
    options.add_study_outputs(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    options.check_study_outputs(args, "sweep")
    dataset = options.load_inputs(args)
    config = options.config_from_args(args, dataset)
    if args.study == "sigmas":
        runs = sigma_study(config.sigmas)
    else:
        try:
            runs = plan([parse_param(text) for text in args.param])
        except ValueError as exc:
            raise SlamvizError(f"sweep: --param {exc}") from None
    if args.init_cross_cov is None:  # a consistent choice swept: every run shares its exact cross-covariances
        config = dataclasses.replace(config, init_cross_cov=options.default_cross_cov(
            [config.jacobians, *(r.value for r in runs if r.parameter == "jacobians")]))
    if family_of(dataset).noise_from_records and (varied := sorted({r.parameter for r in runs} & set(SIGMA_NAMES))):
        raise SlamvizError(
            f"sweep: {dataset.path} gives the noise on each of its lines, so {', '.join(varied)} would change "
            "nothing; sweep update, init_cross_cov or pose_sigmas"
        )
    if len({r.name for r in runs}) != len(runs):
        raise SlamvizError("sweep: two runs would have the same name; list each value once")
    for run in runs:  # a value that cannot be combined with the other options, said before any run
        try:
            run.config(config)
        except (ValueError, SlamvizError) as exc:
            raise SlamvizError(f"sweep: run {run.name}: {exc}") from None
    if (need := snapshot_bytes(dataset) * len(runs)) > MEMORY_LIMIT:
        raise SlamvizError(
            f"sweep: {dataset.path} is too big to sweep: every run keeps P at every step, "
            f"{need / 2**30:.0f} GiB for {len(runs)} runs (at most {MEMORY_LIMIT / 2**30:.0f}); use play for it"
        )
    with Progress(len(runs), "runs") as bar:
        results = run_all(dataset, config, runs, args.workers, args.executor, bar.update)
    table = comparison_table(results, dataset.truth)
    shared = shared_bounds(results, world_bounds(dataset, config), args.ellipse_sigma)  # every run's panel
    blueprint = sweep_blueprint(results, shared)
    default_path = Path("recordings") / f"sweep-{Path(args.data).stem}.rrd"  # a named dataset: its name
    written = write_recording(
        options.target_from_args(args), blueprint, default_path,
        lambda rec: log_sweep(rec, results, dataset, config, args.ellipse_sigma, shared, table),
    )
    out = sys.stderr if args.stdout else None
    if args.json:
        sys.stdout.write(json.dumps({"runs": [_run_json(r) for r in results]}, allow_nan=False) + "\n")
    else:
        say(table, out)
    if written:
        status(f"slamviz: {len(results)} run{'s' * (len(results) != 1)}; wrote {written}", sys.stderr if args.json or args.stdout else None)
    return 0


#: What the runs' kept states may take; a sweep over more is refused before it starts.
MEMORY_LIMIT = 4 * 2**30


def snapshot_bytes(dataset: Dataset) -> int:
    """An upper bound on one run's kept P snapshots: every step's, at the final state size."""
    n = 3 + 2 * dataset.k
    return (len(dataset.records) + 1) * n * n * 8


def comparison_table(results: list[RunResult], truth_data: Truth | None) -> str:
    """Markdown: per run, the final pose sigmas, the mean landmark errors, the mean NIS/dof and
    (with true poses) the mean NEES."""
    truth = any(r.errors is not None for r in results)
    poses = truth_data is not None and truth_data.poses is not None
    head = "| run | final pose sd x (m) | final pose sd y (m) | final pose sd theta (rad) |"  # not the swept sigma_x
    rule = "|---|---:|---:|---:|"
    if truth:
        head += " mean Euclidean (m) | mean Mahalanobis |"
        rule += "---:|---:|"
    head += " mean NIS / dof |" + (" mean NEES |" if poses else "")
    rule += "---:|" + ("---:|" if poses else "")
    scored = any(r.association is not None and r.association["precision"] is not None for r in results)
    if scored:
        head += " precision | recall | map / true landmarks |"
        rule += "---:|---:|---:|"
    rows = [head, rule]
    for r in results:
        sigma = np.sqrt(np.diag(r.final.P)[:3])
        row = f"| {r.run.name} | {sigma[0]:.4f} | {sigma[1]:.4f} | {sigma[2]:.4f} |"
        if truth:  # a run whose map ends empty (every landmark dropped or forgotten) has no errors
            errors = r.errors
            row += " n/a | n/a |" if errors is None else f" {errors.mean_euclidean:.4f} | {errors.mean_mahalanobis:.4f} |"
        nis = r.mean_nis_per_dof
        row += f" {'n/a' if math.isnan(nis) else f'{nis:.3f}'} |"
        if poses:
            row += f" {r.mean_nees(truth_data):.3f} |"
        if scored:
            row += _association_cells(r)
        rows.append(row)
    return "\n".join(rows)


def _association_cells(result: RunResult) -> str:
    """Precision, recall and the map's landmarks against the true ones seen ("known" for a run
    with the data's ids, whose map holds every landmark it saw)."""
    a = result.association
    if a is None:
        k = len(result.final.landmark_ids)
        return f" known | known | {k} / {k} |"
    def share(value: float | None) -> str:
        return "n/a" if value is None else f"{value:.4f}"

    return f" {share(a['precision'])} | {share(a['recall'])} | {a['map_landmarks']} / {a['true_landmarks_seen']} |"


def _run_json(result: RunResult) -> dict[str, object]:
    out: dict[str, object] = {
        "name": result.run.name,
        "params": {result.run.parameter: list(result.run.value) if isinstance(result.run.value, tuple) else result.run.value},
        "final_state": result.final.x.tolist(),
    }
    if result.errors is not None:
        out["mean_euclidean"] = result.errors.mean_euclidean
        out["mean_mahalanobis"] = result.errors.mean_mahalanobis
    if result.association is not None:
        out["association"] = result.association
    return out
