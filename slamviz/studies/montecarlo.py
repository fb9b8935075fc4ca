"""Monte Carlo consistency: many simulated runs of one world, filtered, NEES and NIS per step.

Runs execute in worker processes (``parallel_map``); each run draws fresh noise on the same
world (``Scenario.run``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import repeat

import numpy as np

from slamviz.core.consistency import POSE_DOF, Averaged, average, pose_nees
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.run import run_steps
from slamviz.core.steps import UpdateStep
from slamviz.dataset.simulate import Scenario
from slamviz.errors import DivergenceError, SlamvizError
from slamviz.studies.pool import LOCAL, Executor, parallel_map


@dataclass(frozen=True, eq=False)
class RunStatistics:
    """One run: pose NEES after every step; NIS and its dof at update steps (NaN / 0 elsewhere)."""

    nees: np.ndarray
    nis: np.ndarray
    nis_dof: np.ndarray


def consistency_run(scenario: Scenario, config: FilterConfig, run: int) -> RunStatistics:
    """Simulate run ``run`` of ``scenario`` and filter it with ``config``."""
    try:
        sim = scenario.run(run)
    except ValueError as exc:  # the noise of this run overflows
        raise SlamvizError(f"consistency run {run}: {exc}") from None
    dataset = sim.dataset(f"consistency run {run}")  # the name its errors give
    steps = len(sim.records) + 1
    nees, nis, nis_dof = np.empty(steps), np.full(steps, np.nan), np.zeros(steps, dtype=int)
    for i, step in enumerate(run_steps(filter_for(dataset, config), dataset)):
        with np.errstate(over="ignore"):
            nees[i] = pose_nees(step.posterior, sim.truth.poses[i])
        if not np.isfinite(nees[i]):
            why = "the pose error squares beyond double precision against its covariance"
            raise DivergenceError("the pose NEES is not finite", why).at(i, step.record.line, dataset.path)
        if isinstance(step, UpdateStep) and step.dof:
            nis[i], nis_dof[i] = step.nis, step.dof
    return RunStatistics(nees, nis, nis_dof)


@dataclass(frozen=True, eq=False)
class Consistency:
    """The N-run averages of NEES (3 dof) and NIS, each with its per-step 95% band."""

    runs: int
    nees: Averaged
    nis: Averaged


def monte_carlo(
    scenario: Scenario, config: FilterConfig, runs: int, workers: int | None = None, executor: Executor = LOCAL,
    tick: Callable[[], object] | None = None,
) -> Consistency:
    """``runs`` filtered runs on ``executor`` (locally in ``workers`` processes, default one per
    core), averaged per step; ``tick()`` as each run is done."""
    results = list(parallel_map(
        consistency_run, repeat(scenario), repeat(config), range(runs), workers=workers, chunksize=max(1, runs // 8),
        executor=executor, tick=tick,
    ))
    nees = np.stack([r.nees for r in results])
    nis = np.stack([r.nis for r in results])
    nis_dof = np.stack([r.nis_dof for r in results])
    return Consistency(runs, average(nees, np.full(nees.shape, POSE_DOF)), average(nis, nis_dof))
