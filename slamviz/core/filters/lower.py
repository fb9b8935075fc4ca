"""The lower-triangle storage of P and the BLAS kernels that update it in place.

The EKF keeps only P's lower triangle current (syrk writes one triangle; mirroring the other
would cost more than the update). These functions read and write that storage: the symmetric
matrix built tile by tile, a landmark's 2x2 blocks, triangular solves and the symmetric
downdate (docs/model.md "Update": P - W W^T).
"""

from __future__ import annotations

import os

import numpy as np

from slamviz.core import threads
from slamviz.core.errors import SlamvizError
from slamviz.core.numerics import Matrix

#: From this state size on, the downdate is BLAS syrk and the triangular solve BLAS trsm, both in
#: place (importing scipy.linalg once, ~0.1 s); below it numpy's W @ W.T (a syrk too, into a
#: temporary) and solve cost less than that import.
SCALE_FROM = 200


TILE = 256  # rows of a tile of P, 512 KB: a tile and its transpose stay in cache


def from_lower(B: Matrix, dtype: type | None = None) -> Matrix:
    """The symmetric matrix whose lower triangle is B's (a new array, of ``dtype``, default B's),
    tile by tile: each tile below the diagonal is copied and written transposed above it while
    both are in cache."""
    n = len(B)
    out = np.empty(B.shape, dtype=dtype or B.dtype)
    for i in range(0, n, TILE):
        rows = slice(i, i + TILE)
        for j in range(0, i, TILE):
            cols = slice(j, j + TILE)
            out[rows, cols] = B[rows, cols]
            out[cols, rows] = B[rows, cols].T
        diagonal = B[rows, rows]
        out[rows, rows] = np.where(np.tri(len(diagonal), dtype=bool), diagonal, diagonal.T)
    return out


def solve_lower(L: Matrix, B: Matrix) -> Matrix:
    """L^-1 B for lower-triangular L (k x k) and B (k,) or (k x n). At scale (n >= SCALE_FROM),
    BLAS trsm on B^T = B's own memory in Fortran order: B is overwritten, nothing is copied.
    Below, numpy's solve."""
    if B.ndim == 1 or B.shape[1] < SCALE_FROM:
        return np.linalg.solve(L, B)
    with threads.for_rows(B.shape[1]):
        return _blas().dtrsm(1.0, L, B.T, side=1, lower=1, trans_a=1, overwrite_b=1).T  # (B^T L^-T)^T


def downdate_lower(P: Matrix, W_t: Matrix) -> None:
    """P -= W W^T on (at least) the lower triangle of C-ordered P, in place, given W^T (docs/model.md
    "Update": (I - K H) P = P - K S K^T = P - W W^T)."""
    if len(P) < SCALE_FROM:
        P -= W_t.T @ W_t
        return
    # P's C-order lower triangle is the Fortran-order upper triangle of the same memory (P.T);
    # C-ordered W^T is W in Fortran order, so neither is copied.
    with threads.for_rows(len(P)):
        _blas().dsyrk(-1.0, W_t.T, beta=1.0, c=P.T, overwrite_c=True, trans=0, lower=0)


def _blas():
    """scipy's BLAS wrappers, imported on first use at scale (its OpenBLAS then on one thread)."""
    from scipy.linalg import blas

    threads.settle("scipy")
    return blas


def symmetric_take(lower: Matrix, rows: np.ndarray, cols: np.ndarray) -> Matrix:
    """P[rows][:, cols] (a copy) of the symmetric P whose lower triangle ``lower`` holds: each entry
    read where it is current, P[r, c] for r >= c, else P[c, r]."""
    rows, cols = np.asarray(rows), np.asarray(cols)
    if not len(rows) or not len(cols):
        return np.zeros((len(rows), len(cols)))
    return np.where(rows[:, None] >= cols[None, :], lower[np.ix_(rows, cols)], lower[np.ix_(cols, rows)].T)


def read_only_view(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``: readers see the filter's arrays but cannot change them."""
    view = a.view()
    view.flags.writeable = False
    return view


def check_room(rows: int, new: int) -> None:
    """A ``SlamvizError`` before P grows to ``rows`` x ``rows`` (the old P copied in beside it) past
    this machine's memory: a first scan of 10^5 returns asked for 298 GiB and died in numpy."""
    try:
        memory = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: numpy will say
        return
    needed = 2 * rows * rows * np.dtype(np.float64).itemsize
    if needed > memory:
        raise SlamvizError(
            f"{new} new landmarks would make P {rows} x {rows}, {needed / 2**30:.1f} GiB with the copy, more than "
            f"this machine's {memory / 2**30:.1f} GiB: bound the map (--max-landmarks N, --forget-beyond M)"
        )
