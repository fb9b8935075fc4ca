"""What every filter variant offers: its configuration and the ``Filter`` protocol the run loop
and the sinks use."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, TypeVar, runtime_checkable

from slamviz.core.association.config import AssociationConfig
from slamviz.core.checks import (
    is_count, is_finite, is_positive, require, require_choice, require_kind, require_sigma, shown,
)
from slamviz.core.errors import ConfigError
from slamviz.core.filters.jacobians import JACOBIANS, Jacobians
from slamviz.core.filters.linearisation import Linearisation
from slamviz.core.models import Initialiser, Models
from slamviz.core.models.course import POSE_SIGMAS, Sigmas
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Measurement, Motion
from slamviz.core.reprs import changed, numbers_text
from slamviz.core.steps import InitStep, PoseBelief, PredictStep, State, StateSnapshot, UpdateStep

T = TypeVar("T")
Form = Literal["full", "compressed", "joseph"]
FORMS: tuple[Form, ...] = ("full", "compressed", "joseph")
UpdateMode = Literal["sequential", "batch"]
CrossCov = Literal["zero", "exact"]
UPDATE_MODES: tuple[UpdateMode, ...] = ("sequential", "batch")
CROSS_COV_MODES: tuple[CrossCov, ...] = ("zero", "exact")


@dataclass(frozen=True)
class Region:
    """The compressed form's region policy: A holds the landmarks within ``radius`` (m) of the robot
    when a phase starts; the phase ends when the robot is farther than ``leave`` (m) from where it
    started. With a sensor of range r, ``leave`` + r <= ``radius`` keeps every landmark seen during
    a phase in A. The defaults suit r = 10 m: Guivant and Nebot's leave at 0.9 r, and a radius of
    2 r, where they take 3 r: a smaller A makes each global update cheaper (it costs about
    n_A n_B^2), measured in benchmarks/scale.py."""

    radius: float = 20.0
    leave: float = 9.0

    def __post_init__(self) -> None:
        require("Region.radius", self.radius, is_positive, "a positive number (m)")
        require("Region.leave", self.leave, is_positive, "a positive number (m)")

    def __repr__(self) -> str:
        return changed(self)


@dataclass(frozen=True)
class Forgetting:
    """Marginalisation (ALGORITHMS.md): landmarks farther than ``beyond`` (m) from the robot, and
    beyond the ``most`` landmarks the state may hold the least recently seen (then the farthest),
    are removed from the state, rows and columns: their exact marginal. None: no limit."""

    beyond: float | None = None
    most: int | None = None

    def __post_init__(self) -> None:
        if self.beyond is not None:
            require("Forgetting.beyond", self.beyond, is_positive, "a positive number (m) or None")
        if self.most is not None:
            require("Forgetting.most", self.most, lambda v: is_count(v, 1), "a whole number >= 1 or None")

    def __repr__(self) -> str:
        return changed(self)

    @property
    def active(self) -> bool:
        return self.beyond is not None or self.most is not None


@dataclass(frozen=True)
class FilterConfig:
    """Everything that defines a run of the filter; defaults are the course's (docs/model.md "State").

    Parameters
    ----------
    sigmas : Sigmas
        The course model's noise (R, Q); data whose records carry their noise ignore it.
    initial_pose : (3,) floats
        x (m), y (m), theta (rad) of the first pose.
    initial_pose_sigmas : (3,) floats
        Its standard deviations (m, m, rad).
    update : "sequential" or "batch"
        One landmark after the other, re-linearising in between, or one stacked update per line.
    init_cross_cov : "zero" or "exact"
        The first line's landmarks start uncorrelated (the course run) or with the exact
        first-order cross-covariances.
    association : AssociationConfig
        Which landmark each return observes: the data's ids, or decided by the filter.
    form : "full", "compressed" or "joseph"
        Every update touching all of P, or only the region around the robot (exactly the same
        result, ``compressed.CompressedEkf``), with its ``region`` policy, or the full form with P
        written in Joseph form (``joseph.JosephEkf``).
    forgetting : Forgetting
        Landmarks removed from the state as the robot moves on.
    jacobians : a ``filters.jacobians.JACOBIANS`` entry
        Where the Jacobians are evaluated: at the latest estimate ("current", the plain EKF), or
        the consistent choices (first-estimate, observability-constrained, ideal).
    """

    sigmas: Sigmas = Sigmas()
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_pose_sigmas: tuple[float, float, float] = POSE_SIGMAS
    update: UpdateMode = "sequential"
    init_cross_cov: CrossCov = "zero"
    association: AssociationConfig = AssociationConfig()
    form: Form = "full"
    region: Region = Region()
    forgetting: Forgetting = Forgetting()
    jacobians: str = "current"

    @property
    def at_scale(self) -> bool:
        """The compressed form or forgetting: a run whose recording shows the region, the global
        updates and the landmarks forgotten."""
        return self.form == "compressed" or self.forgetting.active

    def __post_init__(self) -> None:
        for name, choices in (("update", UPDATE_MODES), ("init_cross_cov", CROSS_COV_MODES), ("form", FORMS),
                              ("jacobians", JACOBIANS)):
            require_choice(f"FilterConfig.{name}", getattr(self, name), choices)
        for name, kind in (("sigmas", Sigmas), ("association", AssociationConfig), ("region", Region),
                           ("forgetting", Forgetting)):
            require_kind(f"FilterConfig.{name}", getattr(self, name), kind)
        pose, sigmas = _triple("initial_pose", self.initial_pose), _triple("initial_pose_sigmas", self.initial_pose_sigmas)
        for i, (value, sigma) in enumerate(zip(pose, sigmas)):
            require(f"FilterConfig.initial_pose[{i}]", value, is_finite, "a finite number")
            require_sigma(f"FilterConfig.initial_pose_sigmas[{i}]", sigma)

    def __repr__(self) -> str:
        return changed(self)


def _triple(name: str, values: object) -> tuple:
    """``values`` as a tuple of three (x, y, theta), or a ``ConfigError`` naming the field."""
    try:
        triple = tuple(values)
    except TypeError:
        triple = ()
    if len(triple) != 3:
        raise ConfigError(f"FilterConfig.{name}: expected three numbers (x, y, theta), found {shown(values)}")
    return triple


@runtime_checkable
class Settles(Protocol):
    """A filter with pending work that brings every view up to date at the end of a run (the
    compressed form's last global update)."""

    def settle(self) -> None: ...


@runtime_checkable
class Scoped(Protocol):
    """A filter whose last operation may have changed only part of its state (the compressed
    form's region between global updates): the part the run loop's checks read."""

    def checked_scope(self) -> State: ...


@runtime_checkable
class HoldsAnchors(Protocol):
    """An engine whose state may hold landmarks not yet placed, as their first sighting's locus
    (``core.models.anchored``)."""

    def anchors(self) -> dict[int, tuple[Vector, Vector]]:
        """Each such landmark: (where it was first seen from, its locus a)."""
        ...


@runtime_checkable
class Regional(Protocol):
    """The compressed form as sinks draw it: its region (A, around ``centre``), the landmarks
    outside it (B) and every global update so far."""

    region: Region
    centre: Vector
    updates: list
    b_ids: list[int]

    @property
    def a_ids(self) -> tuple[int, ...]: ...

    def a_means(self) -> Matrix: ...


@runtime_checkable
class StoresLower(Protocol):
    """An engine that keeps only P's lower triangle current: P built from it in a dtype of the
    caller's (a heatmap's float32 in one pass, not P and then a copy of it)."""

    def covariance_as(self, dtype: type) -> Matrix: ...


@runtime_checkable
class Forgets(Protocol):
    """A filter that removes landmarks from its state: where each was when it went, and those that
    went before they were placed (anchors: ``models.anchored``)."""

    forgotten: dict[int, Vector]
    unplaced_forgotten: set[int]


@runtime_checkable
class Associates(Protocol):
    """A filter that decides which landmark each return observes: its running ``tally`` of those
    decisions and, for each landmark it started, the label of the return that started it."""

    tally: object
    origins: dict[int, int | None]


@runtime_checkable
class Places(Protocol):
    """An engine whose new landmarks enter through ``initialiser`` (``core.models.Initialiser``),
    which may keep some waiting (delayed initialisation)."""

    initialiser: Initialiser


@runtime_checkable
class Linearises(Protocol):
    """An engine whose Jacobians are evaluated where its ``jacobians`` says (``filters.jacobians``)."""

    jacobians: Jacobians


def capability(filter: object, kind: type[T]) -> T | None:
    """The first of ``filter`` and the engines behind its layers (each layer's ``engine``) that
    has the capability ``kind`` (a protocol above), or None: layers forward nothing implicitly."""
    while filter is not None:
        if isinstance(filter, kind):
            return filter
        filter = vars(filter).get("engine") if hasattr(filter, "__dict__") else None
    return None


def anchors(filter: Filter) -> dict[int, tuple[Vector, Vector]]:
    """The landmarks ``filter`` holds but has not placed, each (where it was first seen from, its
    locus a) (``HoldsAnchors``); empty for an engine whose landmarks all enter as points."""
    held = capability(filter, HoldsAnchors)
    return {} if held is None else held.anchors()


def unplaced(filter: Filter) -> dict[int, int]:
    """The landmarks ``filter`` observed but has not placed, with their observation counts (a
    delayed initialiser's, ``core.models.delayed``); empty for one that places every landmark at once."""
    places = capability(filter, Places)
    return {} if places is None else dict(places.initialiser.waiting())


def filter_repr(filter: Filter, *details: str) -> str:
    """``Name(landmarks=k, state=3+2k, pose=(x, y, theta), models=MOTION+MEASUREMENT, DETAILS,
    config=...)``, with ``waiting=w`` for the landmarks seen but not yet placed: a filter form's
    repr, one line whatever the map's size."""
    k, waiting = len(filter.landmark_ids), len(unplaced(filter))
    models = "+".join(type(model).__name__ for model in (filter.models.motion, filter.models.measurement))
    parts = [f"landmarks={k}", *([f"waiting={waiting}"] if waiting else []), f"state={3 + 2 * k}",
             f"pose={numbers_text(filter.pose_belief().mean)}", f"models={models}", *details,
             f"config={filter.config!r}"]
    return f"{type(filter).__name__}({', '.join(parts)})"


#: Called after each correction with its ``Linearisation`` (S, W^T and the innovations filled in).
Correction = Callable[[Linearisation], None]


class Filter(State, Protocol):
    """A landmark SLAM filter: the three operations of docs/model.md, each returning an immutable step
    result, and read-only views of its state (``State``) for sinks."""

    config: FilterConfig
    models: Models

    def initialise(self, measurement: Measurement) -> InitStep:
        """Add the landmarks of the first measurement to the state."""
        ...

    def predict(self, control: Motion) -> PredictStep:
        """Apply a control."""
        ...

    def update(self, measurement: Measurement, on_correction: Correction | None = None) -> UpdateStep:
        """Correct with the known landmarks ``measurement`` observes, then add the new ones;
        ``on_correction`` is called after each correction with its ``Linearisation``."""
        ...

    def pose_belief(self) -> PoseBelief:
        """The pose mean and covariance now."""
        ...

    def snapshot(self) -> StateSnapshot:
        """A copy of the state that later steps do not change."""
        ...
