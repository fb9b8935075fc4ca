"""The association settings a run is configured with."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Method = Literal["auto", "known", "nn", "jcbb"]
#: auto: the data's own ids where it has them (``known``), else ``jcbb``.
METHODS: tuple[Method, ...] = ("auto", "known", "nn", "jcbb")

#: Nodes JCBB may visit per scan before it stops and falls back to nearest neighbour.
JCBB_BUDGET = 20_000

#: Scans that must pair a new landmark before it is confirmed. Measured on 200-landmark grid
#: worlds (clutter 2 per scan, detection 0.9, 300 steps, four seeds, jcbb): with 0 the map held
#: 336 landmarks for 200 (clutter became landmarks); with 1, 198-200, precision and recall >=
#: 0.997; with 2, 189-191, and two of the four runs lost track (a tentative landmark is dropped at
#: its first miss, so landmarks glimpsed at the edge of view never settle). On the same world
#: without clutter, 1 maps all 200 too (precision 1.0, against 0.994 with 0).
CONFIRM = 1


@dataclass(frozen=True)
class AssociationConfig:
    """How returns are paired with landmarks.

    Parameters
    ----------
    method : "auto", "known", "nn" or "jcbb"
        The data's ids, nearest neighbour, or joint compatibility branch and bound.
    gate : float
        A pairing must pass the chi-square test of this probability: D^2 < chi2_2(gate) alone,
        and (jcbb) D^2_H < chi2_2k(gate) jointly.
    new_landmark_gate : float
        An unpaired return starts a landmark only if its smallest D^2 to every landmark exceeds
        chi2_2(new_landmark_gate); between the two gates it is discarded.
    confirm : int
        A new landmark is tentative until it has been paired in this many scans after the one that
        started it, and is dropped (marginalised out) at the first scan that does not pair it;
        0 confirms every landmark at once. The default, 1, keeps clutter out of the map
        (``CONFIRM``).
    budget : int
        JCBB's node budget per scan; when it is spent the scan falls back to nearest neighbour.
    """

    method: Method = "auto"
    gate: float = 0.99
    new_landmark_gate: float = 0.9999
    confirm: int = CONFIRM
    budget: int = JCBB_BUDGET

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"association must be one of {METHODS}, not {self.method!r}")
        if not 0 < self.gate < 1 or not 0 < self.new_landmark_gate < 1:
            raise ValueError("the gates are probabilities strictly between 0 and 1")
        if self.new_landmark_gate < self.gate:
            raise ValueError(
                f"the new-landmark gate ({self.new_landmark_gate:g}) must be at least the pairing gate ({self.gate:g})"
            )
        if self.confirm < 0 or self.budget < 1:
            raise ValueError("confirm must be >= 0 and the budget >= 1")
