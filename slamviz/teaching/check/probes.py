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


@dataclass(frozen=True)
class Setting:
    """The model's noise the student's functions are probed with: R and Q of ``sigmas`` and the
    initial pose covariance of ``pose_sigmas`` (default: the course's, MODEL.md "State")."""

    sigmas: Sigmas = Sigmas()
    pose_sigmas: tuple[float, float, float] = POSE_SIGMAS

    @property
    def R(self) -> Matrix:
        return self.sigmas.R

    @property
    def Q(self) -> Matrix:
        return self.sigmas.Q

    @property
    def pose_cov(self) -> Matrix:
        return np.diag(np.square(self.pose_sigmas))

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
    """The stacked z_hat = (beta_hat_j, r_hat_j) of all k landmarks (MODEL.md "Measurement")."""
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


def covariance_findings(
    function: str, label: str, P: Matrix, names: list[str], hint: str
) -> Iterator[Finding]:
    """P = P^T to 1e-9 of its largest entry, and no eigenvalue of (P + P^T)/2 below -1e-9 of the largest
    (MODEL.md "State": P is symmetric positive semi-definite)."""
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
        [f"{label} has the eigenvalue {number(eigenvalues[0])} (largest {number(eigenvalues[-1])})"]
        if low
        else []
    )
    yield finding(
        function,
        "positive semi-definite",
        problems,
        f"{label} is positive semi-definite",
        "a covariance has no negative eigenvalue: look at the signs of what you subtract",
    )
