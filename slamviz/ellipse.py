"""Covariance ellipses as closed polylines (the n-sigma contour of a 2D Gaussian)."""

from __future__ import annotations

import numpy as np

from slamviz.models import Matrix

SAMPLES = 64
SAMPLES_AT_SCALE = 24  # for maps of more than MANY landmarks: 1000 smooth ellipses cost too much
MANY = 100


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
