"""Covariance heatmaps that stay small: max-abs pooling to at most 512 x 512, float16 when safe."""

from __future__ import annotations

import numpy as np

from slamviz.core.numerics import Matrix

LIMIT = 512
FLOAT16_RANGE = (1e-2, 6e4)  # |values| whose float16 rounding (1e-3 relative) a colormap cannot show


def pooling(n: int, limit: int = LIMIT) -> int:
    """The side b of the blocks an n x n matrix is pooled by: ceil(n / limit)."""
    return -(-n // limit)


def pooled(M: Matrix, limit: int = LIMIT) -> Matrix:
    """M reduced by blocks of b x b (b = ceil(n / limit), the last ones partial) to the entry of
    largest |value| in each block, sign kept (the positive one of a +-v tie), so strong
    correlations stay visible; M itself where it is small enough."""
    M = np.asarray(M)
    b = pooling(len(M), limit)
    if b == 1:
        return M
    high, low = _block_reduce(M, b, np.maximum), _block_reduce(M, b, np.minimum)
    return np.where(high >= -low, high, low)


def _block_reduce(M: Matrix, b: int, op: np.ufunc) -> Matrix:
    """``op`` (np.maximum or np.minimum) over each b x b block of M: over every b-th row first
    (whole rows at a time, in place), then over every b-th column of that b times smaller result."""
    rows = M[::b].copy()
    for i in range(1, b):
        part = M[i::b]
        op(rows[: len(part)], part, out=rows[: len(part)])
    out = rows[:, ::b].copy()
    for j in range(1, b):
        part = rows[:, j::b]
        op(out[:, : part.shape[1]], part, out=out[:, : part.shape[1]])
    return out


def compact(M: Matrix) -> Matrix:
    """float16 when the values' scale lies where its rounding is invisible, else float32."""
    scale = max_abs(M) if M.size else 0.0
    low, high = FLOAT16_RANGE
    return M.astype(np.float16 if low <= scale <= high else np.float32)


def heatmap(M: Matrix) -> Matrix:
    """What a heatmap logs: M itself up to LIMIT rows (exact); pooled and compacted above."""
    return np.asarray(M) if len(M) <= LIMIT else compact(pooled(M))


def max_abs(M: Matrix) -> float:
    """max |M_ij|, without forming |M|."""
    return max(float(M.max()), -float(M.min()))


def correlation(P: Matrix) -> Matrix:
    """P normalised to correlations: P_ij / (sigma_i sigma_j), in one new array; 0 in the rows and
    columns of a state without a positive variance (a student's P may have one), which correlates
    with nothing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.sqrt(np.diagonal(P))
        rho = P / sigma[:, None]
        rho /= sigma
    if not (sigma > 0).all():
        rho[~np.isfinite(rho)] = 0.0
    return rho
