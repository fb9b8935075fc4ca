"""``slamviz consistency``: Monte Carlo NEES and NIS against their chi-square bands."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from slamviz.cli.options import (
    add_filter_settings,
    add_study_outputs,
    check_study_outputs,
    config_from_args,
    target_from_args,
)
from slamviz.cli.simulate import add_scenario_options, scenario_from_args
from slamviz.cli.values import whole_number_to
from slamviz.core.consistency import Averaged, dof_summary
from slamviz.core.filters import filter_for
from slamviz.errors import DivergenceError, SlamvizError
from slamviz.sinks.console import Progress, say, status
from slamviz.sinks.rerun.consistency import consistency_blueprint, log_consistency
from slamviz.sinks.rerun.output import write_recording
from slamviz.studies.montecarlo import Consistency, monte_carlo


MAX_RUNS = 10_000  # a study's runs: the bands need tens, the tests 10 to 20


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "consistency",
        help=help,
        description="Simulate SCENARIO --runs times (the same world, fresh noise each run, the "
        "true start drawn from the filter's prior --pose-sigmas), filter every run in parallel "
        "processes, and report the average pose NEES (3 dof) and NIS per step against the "
        "two-sided 95% band of an N-run average. --sim-sigma-* set the noise injected; "
        "--sigma-* the filter's. With the course's heading prior (0.1 rad) EKF-SLAM turns "
        "inconsistent within a few updates: it gains spurious information along the unobservable "
        "heading of the whole map; a tight prior such as --pose-sigmas 0.001,0.001,0.001 shows "
        "the filter's consistency otherwise. --jacobians current,first-estimate,observability-constrained,ideal "
        "runs the plain EKF and the consistent variants side by side on the same draws (with exact initial "
        "cross-covariances unless --init-cross-cov says otherwise).",
    )
    add_scenario_options(parser)
    add_filter_settings(parser, side_by_side=True)
    parser.add_argument("--runs", type=whole_number_to(MAX_RUNS), default=50, metavar="N",
                        help=f"runs (default 50, at most {MAX_RUNS:,})")
    add_study_outputs(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    check_study_outputs(args, "consistency")
    config = config_from_args(args)
    scenario = scenario_from_args(args, start_sigmas=config.initial_pose_sigmas)
    try:
        first = scenario.run(0).dataset("consistency run 0")  # a bad world fails here, before any process starts
    except ValueError as exc:
        raise SlamvizError(f"consistency: {exc}") from None
    for choice in args.jacobians:  # a choice the data can't take is refused before any study runs
        filter_for(first, dataclasses.replace(config, jacobians=choice))
    with Progress(args.runs * len(args.jacobians), "runs") as bar:
        studies = {choice: _study(scenario, config, choice, args, bar) for choice in args.jacobians}
    results = {choice: r for choice, r in studies.items() if isinstance(r, Consistency)}
    if not results:
        choice, exc = next(iter(studies.items()))
        raise SlamvizError(_diverged(choice, exc))
    summary = _summary(studies, scenario.name)
    default_path = Path("recordings") / f"consistency-{scenario.name}.rrd"
    written = write_recording(
        target_from_args(args), consistency_blueprint(results), default_path, lambda rec: log_consistency(rec, results, summary)
    )
    if args.json:
        sys.stdout.write(json.dumps(_as_json(studies), allow_nan=False) + "\n")
    else:
        say(summary, sys.stderr if args.stdout else None)
        if written:
            status(f"slamviz: wrote {written}", sys.stderr if args.stdout else None)
    return 0 if len(results) == len(studies) else 1


def _study(scenario, config, choice: str, args: argparse.Namespace, bar: Progress) -> Consistency | DivergenceError:
    """The Monte Carlo study of one Jacobian choice, its runs counted on ``bar``; with several, a
    divergence is that choice's result (the others still run); with one, it is raised."""
    try:
        return monte_carlo(scenario, dataclasses.replace(config, jacobians=choice), args.runs, args.workers, args.executor,
                           bar.update)
    except DivergenceError as exc:
        if len(args.jacobians) == 1:
            raise
        return exc


def _diverged(choice: str, exc: DivergenceError) -> str:
    """A diverged choice's error, naming the choice (one line, as the study's own)."""
    return f"--jacobians {choice}: {exc}"


def _summary(studies: dict[str, Consistency | DivergenceError], scenario: str) -> str:
    first = next(r for r in studies.values() if isinstance(r, Consistency))
    lines = [f"consistency of {scenario}: {first.runs} runs, {len(first.nees.mean)} steps"]
    for choice, result in studies.items():
        if isinstance(result, DivergenceError):
            lines.append(f"{choice} Jacobians: diverged, {result}")
            continue
        indent = ""
        if len(studies) > 1:
            lines.append(f"{choice} Jacobians:")
            indent = "  "
        for name, averaged in (("NEES", result.nees), ("NIS", result.nis)):
            lines.append(indent + _statistic(name, averaged, result.runs))
    return "\n".join(lines)


def _statistic(name: str, averaged: Averaged, runs: int) -> str:
    """One line: the statistic's dof, its band and the share of steps inside."""
    dof = dof_summary(averaged)
    dof_text = f"{dof} dof" if not isinstance(dof, list) else "dof varying with the landmarks seen"
    band = averaged.band_summary()
    band_text = "per step" if isinstance(dof, list) else f"[{band[0]:.3f}, {band[1]:.3f}]"
    fraction = averaged.fraction_in_band()
    inside = f"inside at {100 * fraction:.1f}% of the steps that have one"
    inside = "no step has one" if math.isnan(fraction) else inside
    return f"{name} ({dof_text}): 95% band of the {runs}-run mean {band_text}; {inside}"


def _as_json(studies: dict[str, Consistency | DivergenceError]) -> dict[str, object]:
    """One choice: {runs, jacobians, nees, nis}; several: {runs, by_jacobians: {choice: {nees, nis}
    or {diverged}}}."""
    def entry(averaged: Averaged) -> dict[str, object]:
        return {
            "dof": dof_summary(averaged),
            "band": averaged.band_summary(),
            "mean_per_step": [_value_or_none(v) for v in averaged.mean.tolist()],
            "fraction_in_band": _value_or_none(averaged.fraction_in_band()),
        }

    def outcome(choice: str, result: Consistency | DivergenceError) -> dict[str, object]:
        if isinstance(result, DivergenceError):
            return {"diverged": _diverged(choice, result)}
        return {"nees": entry(result.nees), "nis": entry(result.nis)}

    runs = next(r for r in studies.values() if isinstance(r, Consistency)).runs
    if len(studies) == 1:
        (choice, result), = studies.items()
        return {"runs": runs, "jacobians": choice, **outcome(choice, result)}
    return {"runs": runs, "by_jacobians": {choice: outcome(choice, r) for choice, r in studies.items()}}


def _value_or_none(value: float) -> float | None:
    """JSON has no NaN: a statistic without a value (NIS at predict steps, a fraction of no steps) is null."""
    return None if math.isnan(value) else value
