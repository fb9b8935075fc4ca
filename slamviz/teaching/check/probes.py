"""What every check shares: the course's setting it probes in, and small numerics for building
cases and naming what differs."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from slamviz.core.models.course import POSE_SIGMAS, Sigmas, measure
from slamviz.core.numerics import Matrix, Vector, wrap
from slamviz.core.steps import state_names
from slamviz.teaching.check.findings import Finding, finding

SEED = 16833


COURSE_K = 6  # the course's data has six landmarks, and students' code often assumes it
OTHER_K = 3
CORRELATION = 0.4  # between every two variables of a correlated noise covariance
COURSE_BEARING = 2.89  # rad: the largest |bearing| measured in the course's data files (2016-2019)


@dataclass(frozen=True)
class Setting:
    """What the student's functions are probed with: ``k`` landmarks, R and Q of ``sigmas`` and the
    initial pose covariance of ``pose_sigmas`` (default: the course's, docs/model.md "State"), diagonal
    as in the course or, ``correlated``, with every correlation ``CORRELATION``; measured bearings
    within ``COURSE_BEARING`` as in the course's data or, ``bearings_near_pi``, just inside +-pi."""

    sigmas: Sigmas = Sigmas()
    pose_sigmas: tuple[float, float, float] = POSE_SIGMAS
    k: int = COURSE_K
    correlated: bool = False
    bearings_near_pi: bool = False

    @property
    def R(self) -> Matrix:
        return self._noise(self.sigmas.R)

    @property
    def Q(self) -> Matrix:
        return self._noise(self.sigmas.Q)

    @property
    def pose_cov(self) -> Matrix:
        return self._noise(np.diag(np.square(self.pose_sigmas)))

    def _noise(self, diagonal: Matrix) -> Matrix:
        if not self.correlated:
            return diagonal
        s = np.sqrt(np.diag(diagonal))
        m = len(s)
        return np.outer(s, s) * (CORRELATION * np.ones((m, m)) + (1 - CORRELATION) * np.eye(m))

    def differs(self) -> str:
        """How this setting differs from the course's, for a note."""
        if self.correlated:
            return "with correlated noise covariances (the course's are diagonal)"
        if self.bearings_near_pi:
            return f"with measured bearings near +-pi (the course's data measures at most {COURSE_BEARING} rad)"
        return f"with k = {self.k} landmarks (the course's data has {COURSE_K})"


def landmark_rays(k: int) -> Matrix:
    """(bearing, range) of k landmarks seen from a pose: bearings spread over (-2.4, 2.4), away
    from +-pi, ranges 2 to 5 m (fixed, so a report is reproducible)."""
    bearings = np.linspace(-2.4, 2.4, k) + 0.13
    ranges = 2.0 + 3.0 * ((np.arange(k) * 0.618) % 1.0)
    return np.column_stack([bearings, ranges])


def state_of(pose: Vector, k: int) -> Vector:
    """The state (pose, then the k landmarks of ``landmark_rays``) seen from ``pose``."""
    rays = landmark_rays(k)
    phi = pose[2] + rays[:, 0]
    points = pose[:2] + rays[:, 1:] * np.column_stack([np.cos(phi), np.sin(phi)])
    return np.concatenate([pose, points.ravel()])


def column(v: Vector) -> Matrix:
    return np.asarray(v, dtype=np.float64).reshape(-1, 1)


def names_of(k: int) -> list[str]:
    """The state's entry names for k landmarks, as the narration names them: x, y, theta, L0.x, ..."""
    return state_names(tuple(range(k)))


def state_difference(a: Vector, b: Vector) -> Vector:
    """a - b with the heading difference wrapped (a student may or may not wrap theta)."""
    d = np.asarray(a, dtype=np.float64) - b
    d[2] = wrap(d[2])
    return d


def measurement_difference(a: Vector, b: Vector) -> Vector:
    """a - b for stacked (beta, r) pairs with every bearing difference wrapped."""
    d = np.asarray(a, dtype=np.float64) - b
    d[0::2] = wrap(d[0::2])
    return d


def measure_all(x: Vector, k: int) -> Vector:
    """The stacked z_hat = (beta_hat_j, r_hat_j) of all k landmarks (docs/model.md "Measurement")."""
    return np.concatenate([measure(x[:3], x[3 + 2 * j : 5 + 2 * j]) for j in range(k)])


def covariance(n: int) -> Matrix:
    """A full, well-conditioned covariance (fixed seed): pose sigmas ~0.1 m / 0.05 rad, landmarks ~0.3 m."""
    A = np.random.default_rng(SEED).normal(size=(n, n))
    sigmas = np.r_[0.1, 0.1, 0.05, np.full(n - 3, 0.3)]
    return sigmas[:, None] * (A @ A.T / n + 0.5 * np.eye(n)) * sigmas[None, :]


def number(v: float) -> str:
    return f"{v:+.3f}" if v == 0 or abs(v) >= 0.01 else f"{v:+.3e}"


def entry_problems(
    label: str, actual: Matrix, expected: Matrix, name: Callable[[int, int], str], atol: float, rtol: float
) -> list[str]:
    """'label[i, j] = name is a, expected e' for every entry outside atol + rtol |e|."""
    problems = []
    for i, j in np.argwhere(np.abs(actual - expected) > atol + rtol * np.abs(expected)):
        a, e = actual[i, j], expected[i, j]
        flipped = abs(e) > atol and abs(a + e) <= atol + rtol * abs(e)
        problems.append(
            f"{label}[{i}, {j}] = {name(i, j)} is {number(a)}, expected {number(e)}"
            + (" (wrong sign)" if flipped else "")
        )
    return problems


def cov_names(names: list[str]) -> Callable[[int, int], str]:
    """Entry names of a covariance over the variables ``names``: cov(x, l0y)."""
    return lambda i, j: f"cov({names[i]}, {names[j]})"


def covariance_findings(function: str, label: str, P: Matrix, names: list[str], hint: str) -> Iterator[Finding]:
    """P = P^T to 1e-9 of its largest entry, and no eigenvalue of (P + P^T)/2 below -1e-9 of the largest
    (docs/model.md "State": P is symmetric positive semi-definite)."""
    scale = max(np.abs(P).max(), 1e-300)
    i, j = np.unravel_index(np.argmax(np.abs(P - P.T)), P.shape)
    problems = []
    if abs(P[i, j] - P[j, i]) > 1e-9 * scale:
        problems.append(
            f"{label}[{i}, {j}] = cov({names[i]}, {names[j]}) is {number(P[i, j])} but "
            f"{label}[{j}, {i}] = cov({names[j]}, {names[i]}) is {number(P[j, i])}"
        )
    yield finding(function, "symmetric", problems, f"{label} is symmetric", hint)
    eigenvalues = np.linalg.eigvalsh((P + P.T) / 2)
    low = eigenvalues[0] < -1e-9 * max(abs(eigenvalues).max(), 1e-300)
    problems = (
        [f"{label} has the eigenvalue {number(eigenvalues[0])} (largest {number(eigenvalues[-1])})"] if low else []
    )
    yield finding(
        function,
        "positive semi-definite",
        problems,
        f"{label} is positive semi-definite",
        "a covariance has no negative eigenvalue: look at the signs of what you subtract",
    )
