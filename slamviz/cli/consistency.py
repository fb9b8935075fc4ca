"""``slamviz consistency``: Monte Carlo NEES and NIS against their chi-square bands."""

from __future__ import annotations

import argparse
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
from slamviz.errors import SlamvizError
from slamviz.sinks.console import say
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
        "the filter's consistency otherwise.",
    )
    add_scenario_options(parser)
    add_filter_settings(parser)
    parser.add_argument("--runs", type=whole_number_to(MAX_RUNS), default=50, metavar="N",
                        help=f"runs (default 50, at most {MAX_RUNS:,})")
    add_study_outputs(parser)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    check_study_outputs(args, "consistency")
    config = config_from_args(args)
    scenario = scenario_from_args(args, start_sigmas=config.initial_pose_sigmas)
    try:
        scenario.run(0)  # a bad world fails here, before any process starts
    except ValueError as exc:
        raise SlamvizError(f"consistency: {exc}") from None
    result = monte_carlo(scenario, config, args.runs, args.workers, args.executor)
    default_path = Path("recordings") / f"consistency-{scenario.name}.rrd"
    written = write_recording(
        target_from_args(args), consistency_blueprint(result), default_path, lambda rec: log_consistency(rec, result, _summary(result, scenario.name))
    )
    if args.json:
        sys.stdout.write(json.dumps(_as_json(result), allow_nan=False) + "\n")
    else:
        say(_summary(result, scenario.name), sys.stderr if args.stdout else None)
        if written:
            say(f"slamviz: wrote {written}", sys.stderr if args.stdout else None)
    return 0


def _summary(result: Consistency, scenario: str) -> str:
    lines = [f"consistency of {scenario}: {result.runs} runs, {len(result.nees.mean)} steps"]
    for name, averaged in (("NEES", result.nees), ("NIS", result.nis)):
        dof = dof_summary(averaged)
        dof_text = f"{dof} dof" if not isinstance(dof, list) else "dof varying with the landmarks seen"
        band = averaged.band_summary()
        band_text = "per step" if isinstance(dof, list) else f"[{band[0]:.3f}, {band[1]:.3f}]"
        fraction = averaged.fraction_in_band()
        inside = f"inside at {100 * fraction:.1f}% of the steps that have one"
        inside = "no step has one" if math.isnan(fraction) else inside
        lines.append(f"{name} ({dof_text}): 95% band of the {result.runs}-run mean {band_text}; {inside}")
    return "\n".join(lines)


def _as_json(result: Consistency) -> dict[str, object]:
    def entry(averaged: Averaged) -> dict[str, object]:
        return {
            "dof": dof_summary(averaged),
            "band": averaged.band_summary(),
            "mean_per_step": [_value_or_none(v) for v in averaged.mean.tolist()],
            "fraction_in_band": _value_or_none(averaged.fraction_in_band()),
        }

    return {"runs": result.runs, "nees": entry(result.nees), "nis": entry(result.nis)}


def _value_or_none(value: float) -> float | None:
    """JSON has no NaN: a statistic without a value (NIS at predict steps, a fraction of no steps) is null."""
    return None if math.isnan(value) else value
