"""The filter's noise standard deviations (docs/model.md "Motion", "Measurement"): what a model family
builds its R and Q from when the records do not carry their own noise."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from slamviz.core.checks import require_sigma
from slamviz.core.numerics import Matrix
from slamviz.core.reprs import changed


@dataclass(frozen=True)
class Sigmas:
    """Noise standard deviations: motion (x, y, alpha in the robot frame) and sensor (beta, r).

    Each is 0 (no noise: a simulated world without it) or a positive number whose square double
    precision holds; anything else is a ``ConfigError`` naming the field and the value.
    """

    sigma_x: float = 0.25
    sigma_y: float = 0.1
    sigma_alpha: float = 0.1
    sigma_beta: float = 0.01
    sigma_r: float = 0.08

    def __post_init__(self) -> None:
        for name, sigma in self.as_dict().items():
            require_sigma(f"Sigmas.{name}", sigma)

    def __repr__(self) -> str:
        return changed(self)

    @property
    def R(self) -> Matrix:
        """Motion noise R = diag(sigma_x^2, sigma_y^2, sigma_alpha^2), robot frame."""
        return np.diag(np.array([self.sigma_x, self.sigma_y, self.sigma_alpha], dtype=np.float64)) ** 2  # squared in doubles, as checked

    @property
    def Q(self) -> Matrix:
        """Sensor noise Q = diag(sigma_beta^2, sigma_r^2) for one landmark's (beta, r)."""
        return np.diag(np.array([self.sigma_beta, self.sigma_r], dtype=np.float64)) ** 2

    def as_dict(self) -> dict[str, float]:
        return asdict(self)
