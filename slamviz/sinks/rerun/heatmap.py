"""Covariance heatmaps that stay small: max-abs pooling by whole landmarks to at most 512 x 512,
float16 when safe."""

from __future__ import annotations

import numpy as np

from slamviz.core.filters import StoresLower, capability
from slamviz.core.numerics import Matrix
from slamviz.core.steps import State

LIMIT = 512
FLOAT16_RANGE = (1e-2, 6e4)  # |values| whose float16 rounding (1e-3 relative) a colormap cannot show


def pooling(n: int, limit: int = LIMIT) -> int:
    """The landmarks b each cell of a heatmap of a state of n = 3 + 2k entries holds: 0 (one state
    a cell, M itself) up to ``limit`` rows; else the fewest that leave at most ``limit`` cells, the
    pose's among them: ceil(k / (limit - 1))."""
    if n <= limit:
        return 0
    return -(-((n - 3) // 2) // (limit - 1))


def pooled(M: Matrix, head: int, width: int) -> Matrix:
    """M reduced to one cell for its first ``head`` rows and columns and one for each ``width``
    after them (the last one partial): (3, 2b) pools a state's P by its pose and b landmarks at a
    time, (1, c) a matrix pooled so already by c of its cells. Each cell is the block's entry of
    largest |value|, sign kept (the positive one of a +-v tie), so strong correlations stay
    visible, and a landmark's x and y are never split between two cells."""
    M = np.asarray(M)

    def reduce(op: np.ufunc) -> Matrix:  # over the rows of each group, then over its columns
        return _by_rows(_by_rows(M, head, width, op).T, head, width, op).T

    high, low = reduce(np.maximum), reduce(np.minimum)
    return np.where(high >= -low, high, low)


def _by_rows(M: Matrix, head: int, width: int, op: np.ufunc) -> Matrix:
    """``op`` (np.maximum or np.minimum) over each group of M's rows, the first ``head``, then
    every ``width``: whole rows at a time, in place (a reduceat over the short groups of a row
    took 17 ms a call on a 2003-state P, this 2)."""
    body = M[head:]
    out = body[::width].copy()
    for i in range(1, width):
        part = body[i::width]
        op(out[: len(part)], part, out=out[: len(part)])
    return np.concatenate([op.reduce(M[:head], axis=0, keepdims=True), out])


def compact(M: Matrix) -> Matrix:
    """float16 when the values' scale lies where its rounding is invisible, else float32."""
    scale = max_abs(M) if M.size else 0.0
    low, high = FLOAT16_RANGE
    return M.astype(np.float16 if low <= scale <= high else np.float32)


def heatmap(M: Matrix, b: int) -> Matrix:
    """What a heatmap logs of a state's M: M itself for ``b`` = 0 (``pooling``: exact), else pooled
    by its pose and ``b`` landmarks a cell, and compacted."""
    return np.asarray(M) if b == 0 else compact(pooled(M, 3, 2 * b))


def max_abs(M: Matrix) -> float:
    """max |M_ij|, without forming |M|."""
    return max(float(M.max()), -float(M.min()))


def covariance(state: State) -> Matrix:
    """P as the heatmaps read it: ``state.P`` up to LIMIT rows; beyond, where it is pooled anyway,
    a float32 copy of it (half the memory traffic), built in one pass from an engine's lower
    triangle (``StoresLower``: 2003 states, 20 ms, against 60 ms for P and then its copy)."""
    if len(state.x) <= LIMIT:
        return state.P
    stores = capability(state, StoresLower)
    return state.P.astype(np.float32) if stores is None else stores.covariance_as(np.float32)


def correlation(P: Matrix, out: Matrix | None = None) -> Matrix:
    """P normalised to correlations: P_ij / (sigma_i sigma_j), in one new array (or in ``out``,
    which may be P itself); 0 in the rows and columns of a state without a positive variance (a
    student's P may have one), which correlates with nothing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.sqrt(np.diagonal(P))
        rho = np.divide(P, sigma[:, None], out=out)
        rho /= sigma
    if not (sigma > 0).all():
        rho[~np.isfinite(rho)] = 0.0
    return rho
