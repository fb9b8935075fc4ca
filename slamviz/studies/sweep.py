"""Parameter studies: the same data filtered with one setting changed at a time, runs in parallel."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, fields
from itertools import repeat

import numpy as np

from slamviz.core.association import METHODS
from slamviz.core.checks import is_open_probability, is_positive
from slamviz.core.consistency import pose_nees
from slamviz.core.evaluation import LandmarkErrors, landmark_errors
from slamviz.core.filters import CROSS_COV_MODES, JACOBIANS, UPDATE_MODES, Associates, FilterConfig, capability, filter_for
from slamviz.core.models.course import Sigmas
from slamviz.core.records import Dataset, Truth
from slamviz.core.run import run_steps
from slamviz.core.steps import StateSnapshot, Step, UpdateStep
from slamviz.errors import ConfigError, SlamvizError
from slamviz.studies.pool import LOCAL, Executor, parallel_map

SIGMA_NAMES = tuple(f.name for f in fields(Sigmas))
ASSOCIATION_PARAMETERS = {"association": "method", "gate": "gate", "new_landmark_gate": "new_landmark_gate"}
PARAMETERS = SIGMA_NAMES + ("pose_sigmas", "update", "init_cross_cov", "jacobians", *ASSOCIATION_PARAMETERS)
STUDY_FACTORS = (0.1, 1.0, 10.0)
#: The parameters that take names, and the names.
CHOICES = {"update": UPDATE_MODES, "init_cross_cov": CROSS_COV_MODES, "jacobians": JACOBIANS, "association": METHODS}


@dataclass(frozen=True)
class Run:
    """One run of a study: its name, the parameter it varies and the value."""

    name: str
    parameter: str
    value: float | str | tuple[float, float, float]

    @property
    def path(self) -> str:
        """The run's entity path segment: its name without the '=' and ':' Rerun would escape."""
        return self.name.replace("=", "_").replace(":", "-")

    def config(self, base: FilterConfig) -> FilterConfig:
        if self.parameter in SIGMA_NAMES:
            return dataclasses.replace(base, sigmas=dataclasses.replace(base.sigmas, **{self.parameter: self.value}))
        if self.parameter == "pose_sigmas":
            return dataclasses.replace(base, initial_pose_sigmas=self.value)
        if self.parameter in ASSOCIATION_PARAMETERS:
            field = ASSOCIATION_PARAMETERS[self.parameter]
            return dataclasses.replace(base, association=dataclasses.replace(base.association, **{field: self.value}))
        return dataclasses.replace(base, **{self.parameter: self.value})


def parse_param(text: str) -> tuple[str, list[float | str]]:
    """``NAME=V1,V2,...`` with NAME a filter option (``sigma_x`` or ``sigma-x``; the values of
    ``pose_sigmas`` are triples ``SX:SY:STHETA``); a ValueError says why not."""
    name, sep, values = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or not values.strip():
        raise ValueError(f"expected NAME=V1,V2,..., found {text!r}")
    check_parameter(name)
    items = [v.strip() for v in values.split(",") if v.strip()]
    if name in CHOICES:
        allowed = CHOICES[name]
        if bad := [v for v in items if v not in allowed]:
            raise ValueError(f"{name} takes {', '.join(allowed)}, not {', '.join(bad)}")
        return name, items
    if name == "pose_sigmas":
        triples = [tuple(v.split(":")) for v in items]
        if any(len(t) != 3 for t in triples):
            raise ValueError(f"pose_sigmas takes triples SX:SY:STHETA, found {values!r}")
        items = [v for t in triples for v in t]
    try:
        if not all(v.isascii() and "_" not in v for v in items):  # as the data formats: no 1_000, no other digits
            raise ValueError(values)
        numbers = [float(v) for v in items]
    except ValueError:
        raise ValueError(f"{name} takes numbers, found {values!r}") from None
    if not all(map(is_positive, numbers)):
        raise ValueError(f"{name} takes positive numbers, found {values!r}")
    if name in ASSOCIATION_PARAMETERS and not all(map(is_open_probability, numbers)):
        raise ValueError(f"{name} takes probabilities strictly between 0 and 1, found {values!r}")
    if name == "pose_sigmas":
        return name, [tuple(numbers[i : i + 3]) for i in range(0, len(numbers), 3)]
    return name, numbers


def check_parameter(name: str) -> None:
    """A ``ConfigError`` (a ValueError) unless a study can vary the filter option ``name``."""
    if name not in PARAMETERS:
        raise ConfigError(f"{name!r} is not a filter option; choose from {', '.join(PARAMETERS)}")


def plan(params: list[tuple[str, list]]) -> list[Run]:
    """One run per value of each parameter (one parameter changed at a time); a ``ConfigError``
    for a parameter with no values (a study that would silently run nothing of it)."""
    if not params:
        raise ConfigError("sweep: no setting to vary")
    for name, values in params:
        if not values:
            raise ConfigError(f"sweep: {name} has no values to run")
    return [Run(f"{name}={_text(value)}", name, value) for name, values in params for value in values]


def _text(value: float | str | tuple[float, ...]) -> str:
    if isinstance(value, tuple):
        return ":".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else value


def sigma_study(base: Sigmas) -> list[Run]:
    """Each sigma at 0.1x, 1x and 10x its value in ``base``, the others unchanged (15 runs)."""
    return plan([(name, [getattr(base, name) * f for f in STUDY_FACTORS]) for name in SIGMA_NAMES])


@dataclass(frozen=True, eq=False)
class RunResult:
    """A filtered run: every step with the state after it, and the errors against truth."""

    run: Run
    steps: list[tuple[Step, StateSnapshot]]
    errors: LandmarkErrors | None
    association: dict | None = None  # ``Tally.as_dict`` when the filter associated the returns

    def __repr__(self) -> str:
        errors = "" if self.errors is None else (f", mean_euclidean={self.errors.mean_euclidean:.4g}, "
                                                 f"mean_mahalanobis={self.errors.mean_mahalanobis:.4g}")
        return f"RunResult({self.run.name!r}, steps={len(self.steps)}{errors})"

    @property
    def final(self) -> StateSnapshot:
        return self.steps[-1][1]

    def mean_nees(self, truth: Truth | None) -> float:
        """The pose NEES averaged over the steps (NaN without true poses)."""
        if truth is None or truth.poses is None:
            return float("nan")
        beliefs = [s.posterior for s, _ in self.steps]
        return float(np.mean([pose_nees(b, p) for b, p in zip(beliefs, truth.poses)]))

    @property
    def mean_nis_per_dof(self) -> float:
        updates = [s for s, _ in self.steps if isinstance(s, UpdateStep) and s.dof]
        return float(np.mean([s.nis / s.dof for s in updates])) if updates else float("nan")


def sweep_run(dataset: Dataset, config: FilterConfig, run: Run) -> RunResult:
    """Filter ``dataset`` with ``run``'s setting applied to ``config``."""
    engine = filter_for(dataset, run.config(config))
    truth = dataset.truth
    try:
        steps = [(step, engine.snapshot()) for step in run_steps(engine, dataset)]
        associates = capability(engine, Associates)
        errors = landmark_errors(engine, truth) if truth is not None else None
        return RunResult(run, steps, errors, None if associates is None else associates.tally.as_dict())
    except SlamvizError as exc:
        raise SlamvizError(f"sweep run {run.name}: {exc}") from None


def run_all(
    dataset: Dataset, config: FilterConfig, runs: list[Run], workers: int | None = None, executor: Executor = LOCAL,
    tick: Callable[[], object] | None = None,
) -> list[RunResult]:
    """Every run on ``executor`` (locally in spawned worker processes, default one per core), in the
    order given; ``tick()`` as each is done."""
    return list(parallel_map(sweep_run, repeat(dataset), repeat(config), runs, workers=workers, executor=executor,
                             tick=tick))
