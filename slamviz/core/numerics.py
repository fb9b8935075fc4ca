"""Shared numerics: array aliases that say the shape, angle wrapping, covariance ellipses,
central finite differences. Everyone uses these instead of private copies."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Literal

import numpy as np
import numpy.typing as npt

Vector = npt.NDArray[np.float64]
Pose = Annotated[Vector, Literal[3]]
Point2D = Annotated[Vector, Literal[2]]
Matrix = npt.NDArray[np.float64]

SAMPLES = 64
SAMPLES_AT_SCALE = 24  # for maps of more than MANY landmarks: 1000 smooth ellipses cost too much
MANY = 100


def wrap(angle: float | Vector) -> float | Vector:
    """Map angles into [-pi, pi) (docs/model.md: ``wrap``)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def symmetric(M: Matrix) -> Matrix:
    """(M + M^T) / 2: removes the rounding asymmetry of a small product like G P G^T."""
    return 0.5 * (M + M.T)


def ellipse_points(mean: Matrix, cov: Matrix, n_sigma: float, samples: int = SAMPLES) -> Matrix:
    """Points p with (p - m)^T C^-1 (p - m) = n_sigma^2, closed (first point repeated).

    ``mean`` (..., 2) and ``cov`` (..., 2, 2) give (..., samples + 1, 2): with C = V diag(lam) V^T,
    p = m + n_sigma V diag(sqrt(lam)) (cos t, sin t).
    """
    lam, V = np.linalg.eigh(np.asarray(cov))
    axes = V * (n_sigma * np.sqrt(np.clip(lam, 0.0, None)))[..., None, :]
    t = np.linspace(0.0, 2 * np.pi, samples + 1)
    t[-1] = 0.0
    circle = np.stack([np.cos(t), np.sin(t)])  # (2, samples + 1)
    return np.asarray(mean)[..., None, :] + np.swapaxes(axes @ circle, -1, -2)


def jacobian(
    f: Callable[[Vector], Vector], x: Vector, difference: Callable[[Vector, Vector], Vector] = np.subtract, h: float = 1e-6
) -> Matrix:
    """d f / d x by central differences, (len f(x), len x): column j is
    difference(f(x + h e_j), f(x - h e_j)) / 2h (``difference`` wraps angles where f has them)."""
    x = np.asarray(x, dtype=np.float64)
    columns = []
    for j in range(len(x)):
        e = np.zeros_like(x)
        e[j] = h
        columns.append(np.asarray(difference(f(x + e), f(x - e))) / (2 * h))
    return np.stack(columns, axis=-1)


def every_landmark_block(P: Matrix, first: int = 3) -> Matrix:
    """``landmark_blocks`` of every landmark of a state laid out as (pose, l1, l2, ...), (k, 2, 2),
    read with strided slices rather than an index array; ``first``: where l1 starts (0 for a block
    of landmarks alone)."""
    d, off = np.diagonal(P), np.diagonal(P, -1)
    blocks = np.empty(((len(P) - first) // 2, 2, 2))
    blocks[:, 0, 0], blocks[:, 1, 1] = d[first::2], d[first + 1 :: 2]
    blocks[:, 0, 1] = blocks[:, 1, 0] = off[first::2]
    return blocks


def landmark_blocks(P: Matrix, starts: np.ndarray) -> Matrix:
    """The 2x2 diagonal blocks (m, 2, 2) of P at state indices ``starts``, read from the
    diagonal and the lower neighbour P[s + 1, s] only (a filter may keep just the lower triangle)."""
    d, off = np.diagonal(P), np.diagonal(P, -1)
    blocks = np.empty((len(starts), 2, 2))
    blocks[:, 0, 0], blocks[:, 1, 1] = d[starts], d[starts + 1]
    blocks[:, 0, 1] = blocks[:, 1, 0] = off[starts]
    return blocks
