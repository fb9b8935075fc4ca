"""Drive a student's filter over a dataset like the course's main loop, beside the reference engine.

The student's functions see the course's shapes (student.py). The reference engine runs in both
update modes with zero initial cross-covariance (what the course's loop builds), and the mode
whose run the student's stays closest to is the one reported. Each student step becomes a step
result with a state view, so the usual recorder draws the student's run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from slamviz.core.filters import UPDATE_MODES, EkfSlam, FilterConfig
from slamviz.core.numerics import Matrix, Vector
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
    if not isinstance(k_student, (int, np.integer)) or k_student != k:
        raise StudentFailure("init_landmarks", f"returned k = {k_student!r}, the data has {k} landmarks")
    try:
        landmarks, landmark_cov = np.asarray(landmarks, dtype=float), np.asarray(landmark_cov, dtype=float)
    except (TypeError, ValueError):
        raise StudentFailure("init_landmarks", "returned landmark or landmark_cov that are not numeric arrays") from None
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
    """The first step where the student's output leaves the reference, and the entries that do."""

    step: int
    function: str
    line: int
    entries: tuple[tuple[str, float, float], ...]  # (name, student, reference), largest first
    largest: float

    def describe(self) -> str:
        listed = "; ".join(f"{name}: {s:.6g} instead of {r:.6g} (off by {s - r:+.3g})" for name, s, r in self.entries)
        return f"first departure at step {self.step} (line {self.line}), in {self.function}: {listed}"


def first_departure(run: StudentRun, reference: list[tuple[Vector, Matrix]]) -> Departure | None:
    """The first step whose x or P differs from ``reference`` beyond the tolerance."""
    for index, ((step, state), (x_ref, P_ref)) in enumerate(zip(run.steps, reference)):
        names = state_names(state.landmark_ids)
        rows, cols = np.triu_indices(len(x_ref))
        in_x = _off([(names[i], state.x[i], x_ref[i]) for i in range(len(x_ref))])
        in_P = _off([(f"P[{names[i]}, {names[j]}]", state.P[i, j], P_ref[i, j]) for i, j in zip(rows, cols)])
        if in_x or in_P:
            entries = in_x[:LISTED] + in_P[: max(LISTED - len(in_x[:LISTED]), 2)]
            largest = max(abs(s - r) for _, s, r in in_x + in_P)
            return Departure(index, FUNCTION_OF[step.kind], step.record.line, tuple(entries), largest)
    return None


def _off(candidates: list[tuple[str, float, float]]) -> list[tuple[str, float, float]]:
    """The (name, student, reference) beyond the tolerance, largest difference first."""
    off = [(name, float(s), float(r)) for name, s, r in candidates if abs(s - r) > TOLERANCE * (1 + abs(r))]
    return sorted(off, key=lambda e: abs(e[1] - e[2]), reverse=True)


@dataclass(frozen=True, eq=False)
class Verdict:
    """Which reference mode the student's run matches, and where it departs from it (if at all)."""

    mode: str
    reference: list[tuple[Vector, Matrix]]
    departure: Departure | None


def judge(run: StudentRun, dataset: Dataset, config: FilterConfig) -> Verdict:
    """Compare with the reference in both modes; keep the one the student follows longest (and,
    departing at the same step, the one they depart from least)."""
    verdicts = []
    for mode in UPDATE_MODES:
        reference = reference_states(dataset, config, mode)
        verdicts.append(Verdict(mode, reference, first_departure(run, reference)))

    def closeness(v: Verdict) -> tuple[int, float]:
        return (len(run.steps), 0.0) if v.departure is None else (v.departure.step, -v.departure.largest)

    return max(verdicts, key=closeness)
