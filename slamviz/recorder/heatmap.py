"""Covariance heatmaps that stay small: max-abs pooling to at most 512 x 512, float16 when safe."""

from __future__ import annotations

import numpy as np

from slamviz.models import Matrix

LIMIT = 512
FLOAT16_RANGE = (1e-2, 6e4)  # |values| whose float16 rounding (1e-3 relative) a colormap cannot show


def pooled(M: Matrix, limit: int = LIMIT) -> Matrix:
    """M reduced by blocks of b x b (b = ceil(n / limit)) to the entry of largest |value| in each
    block, sign kept, so strong correlations stay visible; M itself where it is small enough."""
    n = len(M)
    b = -(-n // limit)
    if b == 1:
        return np.asarray(M)
    size = -(-n // b) * b
    padded = np.zeros((size, size))
    padded[:n, :n] = M
    blocks = padded.reshape(size // b, b, size // b, b).transpose(0, 2, 1, 3).reshape(size // b, size // b, b * b)
    pick = np.abs(blocks).argmax(axis=2)
    return np.take_along_axis(blocks, pick[..., None], axis=2)[..., 0]


def compact(M: Matrix) -> Matrix:
    """float16 when the values' scale lies where its rounding is invisible, else float32."""
    scale = float(np.abs(M).max()) if M.size else 0.0
    low, high = FLOAT16_RANGE
    return M.astype(np.float16 if low <= scale <= high else np.float32)


def heatmap(M: Matrix) -> Matrix:
    """What a heatmap logs: M itself up to LIMIT rows (exact); pooled and compacted above."""
    return np.asarray(M) if len(M) <= LIMIT else compact(pooled(M))


def correlation(P: Matrix) -> Matrix:
    """P normalised to correlations: P_ij / (sigma_i sigma_j)."""
    sigma = np.sqrt(np.diagonal(P))
    return P / np.outer(sigma, sigma)
