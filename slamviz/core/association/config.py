"""The association settings a run is configured with."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from slamviz.core.checks import is_count, is_open_probability, require, require_choice
from slamviz.core.reprs import changed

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
        require_choice("AssociationConfig.method", self.method, METHODS)
        for name in ("gate", "new_landmark_gate"):
            require(f"AssociationConfig.{name}", getattr(self, name), is_open_probability,
                    "a probability strictly between 0 and 1")
        require("AssociationConfig.new_landmark_gate", self.new_landmark_gate, lambda v: v >= self.gate,
                f"at least the pairing gate ({self.gate:g})")
        require("AssociationConfig.confirm", self.confirm, lambda v: is_count(v, 0), "a whole number >= 0")
        require("AssociationConfig.budget", self.budget, lambda v: is_count(v, 1), "a whole number >= 1")

    def __repr__(self) -> str:
        return changed(self)
