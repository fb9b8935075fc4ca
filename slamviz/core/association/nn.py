"""Nearest neighbour (Probabilistic Robotics 10.3): each return paired with the nearest landmark
it is individually compatible with, each landmark used at most once per scan."""

from __future__ import annotations

import numpy as np

from slamviz.core.numerics import Matrix

UNPAIRED = -1


def nearest_neighbour(D2: Matrix, threshold: float) -> np.ndarray:
    """pairing (m,): the landmark column of each return (``UNPAIRED`` for none), from the squared
    distances D2 (m, n) and the individual gate ``threshold``. The compatible pairs are taken in
    increasing D^2, skipping a return or a landmark already taken (the globally greedy choice)."""
    pairing = np.full(len(D2), UNPAIRED)
    rows, cols = np.nonzero(D2 < threshold)
    taken: set[int] = set()
    for k in np.argsort(D2[rows, cols], kind="stable"):
        i, j = int(rows[k]), int(cols[k])
        if pairing[i] == UNPAIRED and j not in taken:
            pairing[i] = j
            taken.add(j)
    return pairing
