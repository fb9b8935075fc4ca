"""What a simulated run happens in: the true landmarks and the controls (or a driver's steering)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from slamviz.core.numerics import Matrix


@dataclass(frozen=True, eq=False)
class World:
    """What a run happens in: true landmarks (N, 2) and the commanded controls."""

    landmarks: Matrix
    controls: tuple[tuple[float, float], ...]
    #: Instead of fixed controls: the control to give at each step, from the true pose (a driver
    #: following streets), for ``steps`` steps.
    steer: Callable[[np.ndarray], tuple[float, float]] | None = None
    steps: int = 0
    measure_every: int = 1  # a measurement after every N-th control

    def commands(self) -> Iterator[Callable[[np.ndarray], tuple[float, float]]]:
        """Each step's control, as a function of the true pose."""
        if self.steer is None:
            return (lambda _pose, c=c: c for c in self.controls)
        return (self.steer for _ in range(self.steps))
