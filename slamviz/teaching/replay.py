"""Drive a student's filter over a dataset like the course's main loop, beside the reference engine.

The student's functions see the course's shapes (student.py). Each function is judged on its own:
at every step the reference engine (zero initial cross-covariance, what the course's loop builds)
takes the same step from the state the student's previous step left, in both update modes, and
the mode the student's update follows longest is the one reported. Each student step becomes a
step result with a state view, so the usual recorder draws the student's run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from slamviz.core.filters import UPDATE_MODES, EkfSlam, FilterConfig
from slamviz.core.numerics import Matrix, Vector, wrap
from slamviz.core.records import Control, Dataset
from slamviz.core.run import run_steps
from slamviz.core.steps import InitStep, PoseBelief, PredictStep, StateSnapshot, Step, UpdateStep, frozen, state_names
from slamviz.errors import SlamvizError
from slamviz.teaching.student import StudentFailure, StudentFilter

TOLERANCE = 1e-6  # an entry departs when |student - reference| > TOLERANCE * (1 + |reference|)
FUNCTION_OF = {"init": "init_landmarks", "predict": "predict", "update": "update"}
LISTED = 5


@dataclass(frozen=True, eq=False)
class StudentRun:
    """The student's steps (each with its state) until the end or their first failure."""

    steps: list[tuple[Step, StateSnapshot]]
    failure: StudentFailure | None = None
    failed_record_line: int | None = None


def run_student(student: StudentFilter, dataset: Dataset, config: FilterConfig) -> StudentRun:
    """The course's main loop on the student's functions."""
    if not dataset.course_layout:
        raise SlamvizError(f"{dataset.path}: --filter drives the course's functions, which need course-format data")
    k, n = dataset.k, 3 + 2 * dataset.k
    R, Q = config.sigmas.R, config.sigmas.Q
    pose = np.array(config.initial_pose, dtype=np.float64).reshape(3, 1)
    pose_cov = np.diag(np.square(config.initial_pose_sigmas))
    steps: list[tuple[Step, StateSnapshot]] = []
    line = dataset.first.line
    try:
        out = student.call("init_landmarks", dataset.first.z.reshape(-1, 1), Q, pose, pose_cov)
        k_student, landmarks, landmark_cov = _init_outputs(out, k)
        X = np.vstack([pose, landmarks])
        P = np.zeros((n, n))
        P[:3, :3], P[3:, 3:] = pose_cov, landmark_cov
        state = _state(X, P)
        steps.append((InitStep(dataset.first, tuple(range(k)), _belief(state)), state))
        for record in dataset.records:
            line = record.line
            prior = _belief(state)
            if isinstance(record, Control):
                u = np.array([[record.d], [record.alpha]])
                X, P = student.call("predict", X, P, u, R, k_student, shapes=((n, 1), (n, n)))
                state = _state(X, P)
                steps.append((PredictStep(record, prior, _belief(state)), state))
            else:
                z = record.z.reshape(-1, 1)
                X, P = student.call("update", X, P, z, Q, k_student, shapes=((n, 1), (n, n)))
                state = _state(X, P)
                steps.append((UpdateStep(record, prior, _belief(state), (), 0.0, 0), state))
    except StudentFailure as failure:
        return StudentRun(steps, failure, line)
    return StudentRun(steps)


def _init_outputs(out: object, k: int) -> tuple[int, np.ndarray, np.ndarray]:
    if not isinstance(out, tuple) or len(out) != 3:
        raise StudentFailure("init_landmarks", "expected it to return (k, landmark, landmark_cov)")
    k_student, landmarks, landmark_cov = out
    if not isinstance(k_student, int) or k_student != k:
        shown = k_student.tolist() if isinstance(k_student, np.ndarray) else k_student
        raise StudentFailure(
            "init_landmarks", f"returned k = {shown!r}, expected the int {k}: the data has {k} landmarks"
        )
    try:
        landmarks, landmark_cov = np.asarray(landmarks, dtype=float), np.asarray(landmark_cov, dtype=float)
    except (TypeError, ValueError):
        raise StudentFailure(
            "init_landmarks", "returned landmark or landmark_cov that are not numeric arrays"
        ) from None
    if not (np.all(np.isfinite(landmarks)) and np.all(np.isfinite(landmark_cov))):
        raise StudentFailure("init_landmarks", "returned NaN or infinity in landmark or landmark_cov")
    if landmarks.shape != (2 * k, 1) or landmark_cov.shape != (2 * k, 2 * k):
        raise StudentFailure(
            "init_landmarks",
            f"returned landmark {landmarks.shape} and landmark_cov {landmark_cov.shape}, expected "
            f"{(2 * k, 1)} and {(2 * k, 2 * k)}",
        )
    return k, landmarks, landmark_cov


def _state(X: np.ndarray, P: np.ndarray) -> StateSnapshot:
    return StateSnapshot(frozen(np.ravel(X)), frozen(P), tuple(range((len(X) - 3) // 2)))


def _belief(state: StateSnapshot) -> PoseBelief:
    return PoseBelief(frozen(state.x[:3]), frozen(state.P[:3, :3]))


def reference_states(dataset: Dataset, config: FilterConfig, update: str) -> list[tuple[Vector, Matrix]]:
    """The reference engine's (x, P) after every step, in ``update`` mode, as the course's loop."""
    engine = EkfSlam(dataclasses.replace(config, update=update, init_cross_cov="zero"))
    return [(engine.x.copy(), engine.P.copy()) for _ in run_steps(engine, dataset)]


@dataclass(frozen=True)
class Departure:
    """The first step where a student function's output leaves the reference's, and the entries that do."""

    step: int
    function: str
    line: int
    entries: tuple[tuple[str, float, float], ...]  # (name, student, reference), largest first
    largest: float

    def describe(self) -> str:
        listed = "; ".join(f"{name}: {s:.6g} instead of {r:.6g} (off by {s - r:+.3g})" for name, s, r in self.entries)
        return f"{self.function} first departs at step {self.step} (line {self.line}): {listed}"


def departure(index: int, step: Step, state: StateSnapshot, x_ref: Vector, P_ref: Matrix) -> Departure | None:
    """Where ``state`` differs from (x_ref, P_ref) beyond the tolerance; the heading is compared
    modulo 2 pi (the course wraps only bearings, so a student's theta may or may not be wrapped)."""
    names = state_names(state.landmark_ids)
    x = np.array(state.x, dtype=np.float64)
    x[2] = x_ref[2] + wrap(x[2] - x_ref[2])
    rows, cols = np.triu_indices(len(x_ref))
    in_x = _off([(names[i], x[i], x_ref[i]) for i in range(len(x_ref))])
    in_P = _off([(f"P[{names[i]}, {names[j]}]", state.P[i, j], P_ref[i, j]) for i, j in zip(rows, cols)])
    if not (in_x or in_P):
        return None
    entries = in_x[:LISTED] + in_P[: max(LISTED - len(in_x[:LISTED]), 2)]
    largest = max(abs(s - r) for _, s, r in in_x + in_P)
    return Departure(index, FUNCTION_OF[step.kind], step.record.line, tuple(entries), largest)


def function_departures(run: StudentRun, dataset: Dataset, config: FilterConfig, mode: str) -> dict[str, Departure]:
    """Per function, the first step whose output differs from the reference function applied to
    the student's own input (the state the student's previous step left), so that each function
    is judged on its own: a wrong predict does not make a right update depart."""
    config = dataclasses.replace(config, update=mode, init_cross_cov="zero")
    found: dict[str, Departure] = {}
    previous: StateSnapshot | None = None
    for index, (step, state) in enumerate(run.steps):
        if FUNCTION_OF[step.kind] not in found:
            engine = EkfSlam(config) if previous is None else EkfSlam.holding(previous, config)
            if isinstance(step, InitStep):
                engine.initialise(dataset.first)
            elif isinstance(step, PredictStep):
                engine.predict(step.record)
            else:
                engine.update(step.record)
            if (off := departure(index, step, state, engine.x, engine.P)) is not None:
                found[off.function] = off
        previous = state
    return found


def _off(candidates: list[tuple[str, float, float]]) -> list[tuple[str, float, float]]:
    """The (name, student, reference) beyond the tolerance, largest difference first."""
    off = [(name, float(s), float(r)) for name, s, r in candidates if abs(s - r) > TOLERANCE * (1 + abs(r))]
    return sorted(off, key=lambda e: abs(e[1] - e[2]), reverse=True)


@dataclass(frozen=True, eq=False)
class Verdict:
    """Which reference mode the student's run matches, its run in that mode (for the recording's
    difference views), and each function's first departure (none: the student follows it)."""

    mode: str
    reference: list[tuple[Vector, Matrix]]
    departures: dict[str, Departure]


def judge(run: StudentRun, dataset: Dataset, config: FilterConfig) -> Verdict:
    """Compare with the reference in both update modes; keep the one the student's ``update``
    follows longest (and, departing at the same step, the one it departs from least). Only the
    update tells the modes apart: init and predict are the same in both."""

    def closeness(departures: dict[str, Departure]) -> tuple[int, float]:
        update = departures.get("update")
        return (len(run.steps), 0.0) if update is None else (update.step, -update.largest)

    by_mode = {mode: function_departures(run, dataset, config, mode) for mode in UPDATE_MODES}
    mode = max(UPDATE_MODES, key=lambda m: closeness(by_mode[m]))
    return Verdict(mode, reference_states(dataset, config, mode), by_mode[mode])
