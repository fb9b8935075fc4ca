"""The compressed form's storage: a symmetric P held as its parts, P_AA, P_AB and P_BB's lower
triangle (A, then B), and the block copies that gather parts of it in another order.

A fancy gather (``P[np.ix_(idx, idx)]``) of a 10^4 x 10^4 matrix is ~7x slower than copying the
same entries as a few contiguous blocks; the landmarks that change places between A and B, or
that A's landmarks break B's runs in the public order, make a few dozen runs, not thousands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.filters.lower import TILE, from_lower
from slamviz.core.numerics import Matrix

MANY_RUNS = 256  # runs of an order beyond which a fancy gather costs less than block copies


def entries(landmarks: np.ndarray, offset: int = 0) -> np.ndarray:
    """The state entries (x, y of each) of the landmarks at positions ``landmarks``, after ``offset``."""
    return (offset + 2 * landmarks[:, None] + np.arange(2)).ravel().astype(int)


def runs(idx: np.ndarray, split: int | None = None) -> list[tuple[int, int, int]]:
    """(first entry, position in idx, length) of each run of consecutive entries of ``idx``, none
    crossing ``split``."""
    cut = np.diff(idx) != 1
    if split is not None:
        cut |= idx[1:] == split
    breaks = np.flatnonzero(cut) + 1
    return [(int(idx[a]), int(a), int(b - a)) for a, b in zip(np.r_[0, breaks], np.r_[breaks, len(idx)])]


def gather_into(out: Matrix, P: Matrix, idx: np.ndarray) -> None:
    """out = P[idx][:, idx] for sorted ``idx``, copied block by block over its runs."""
    if not len(idx):
        return
    spans = runs(idx)
    if len(spans) > 32:
        out[...] = P[np.ix_(idx, idx)]
        return
    for r, i, h in spans:
        for c, j, w in spans:
            out[i : i + h, j : j + w] = P[r : r + h, c : c + w]


def put_mirrored(out: Matrix, i: int, j: int, block: Matrix) -> None:
    """out[i:, j:] = block and, off the diagonal (i != j), out[j:, i:] = block^T, tile by tile so
    that each tile and its transpose stay in cache."""
    if i == j:
        out[i : i + len(block), j : j + len(block)] = block
        return
    h, w = block.shape
    for a in range(0, h, TILE):
        for b in range(0, w, TILE):
            tile = block[a : a + TILE, b : b + TILE]
            out[i + a : i + a + len(tile), j + b : j + b + tile.shape[1]] = tile
            out[j + b : j + b + tile.shape[1], i + a : i + a + len(tile)] = tile.T


@dataclass(frozen=True)
class Partitioned:
    """The symmetric [[P_AA, P_AB], [P_BA, P_BB]]: P_AA whole, P_BB's lower triangle current."""

    P_AA: Matrix
    P_AB: Matrix
    P_BB: Matrix

    def whole(self) -> Matrix:
        """The matrix itself, A's entries then B's (a new array)."""
        n_a, n_b = len(self.P_AA), len(self.P_BB)
        full = np.empty((n_a + n_b, n_a + n_b))
        full[:n_a, :n_a] = self.P_AA
        full[:n_a, n_a:] = self.P_AB
        full[n_a:, :n_a] = self.P_AB.T
        full[n_a:, n_a:] = from_lower(self.P_BB)
        return full

    def gathered(self, idx: np.ndarray, dtype: type = np.float64) -> Matrix:
        """whole()[idx][:, idx] (a new array of ``dtype``) for a permutation ``idx``: block by
        block over its runs, each block read from the part where it is current and written with
        its mirror image; a fancy gather of ``whole()`` when the runs are many."""
        spans = runs(idx, split=len(self.P_AA))
        if len(spans) > MANY_RUNS:
            return self.whole()[np.ix_(idx, idx)].astype(dtype, copy=False)
        out = np.empty((len(idx), len(idx)), dtype=dtype)
        for p, (r, i, h) in enumerate(spans):
            for c, j, w in spans[: p + 1]:
                put_mirrored(out, i, j, self.block(r, h, c, w))
        return out

    def block(self, r: int, h: int, c: int, w: int) -> Matrix:
        """whole()[r:r+h, c:c+w] for two runs each within A or within B, equal or disjoint."""
        n_a = len(self.P_AA)
        if c < n_a:
            return self.P_AA[r : r + h, c : c + w] if r < n_a else self.P_AB[c : c + w, r - n_a : r - n_a + h].T
        if r < n_a:
            return self.P_AB[r : r + h, c - n_a : c - n_a + w]
        r, c = r - n_a, c - n_a
        if r == c:
            return from_lower(self.P_BB[r : r + h, r : r + h])
        return self.P_BB[r : r + h, c : c + w] if r > c else self.P_BB[c : c + w, r : r + h].T
