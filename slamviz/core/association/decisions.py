"""What an association decided for one scan, and how it scores against the truth.

A return's verdict compares the decision with its ``source`` (the true landmark it came from, or
None for clutter), read only after the decision is taken: the filter never sees it before.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from slamviz.core.records import Measurement

#: The verdicts, against the truth. "correct", "wrong", "spurious": the return was paired; with its
#: own landmark, another one, or it was clutter. "missed": a return of a mapped landmark that was
#: not paired with it ("duplicate": it started a second landmark). "new": it started its true
#: landmark's first; "clutter-new": clutter started one. "discarded", "clutter-discarded": between
#: the gates, from a landmark not yet mapped, or clutter.
VERDICTS = ("correct", "wrong", "spurious", "missed", "duplicate", "new", "clutter-new", "discarded", "clutter-discarded")


def judge(decision: str, origin: int | None, source: int | None, mapped: set[int]) -> str:
    """The verdict (``VERDICTS``) on a return from true landmark ``source`` (None: clutter): it was
    "paired" with a landmark started from ``origin``, started a "new" one, or was "discarded";
    ``mapped`` are the true landmarks the map held before the scan."""
    if decision == "paired":
        if source is None:
            return "spurious"
        return "correct" if origin == source else "wrong"
    if source is None:
        return "clutter-new" if decision == "new" else "clutter-discarded"
    if source in mapped:
        return "duplicate" if decision == "new" else "missed"
    return "new" if decision == "new" else "discarded"


@dataclass(frozen=True, eq=False)
class Return:
    """One return of a scan: what was decided for it, and why.

    ``landmark`` is the id it was paired with or started (None when discarded); ``candidates``
    are (landmark id, D^2) of the nearest landmarks within the new-landmark gate, nearest first;
    ``verdict`` is None when the truth is not known; ``tentative``: the landmark it was paired
    with was tentative, and was started again from this return."""

    index: int
    decision: str  # "paired", "new" or "discarded"
    landmark: int | None
    candidates: tuple[tuple[int, float], ...]
    source: int | None = None
    verdict: str | None = None
    tentative: bool = False  # paired with a tentative landmark, which it started again


@dataclass(frozen=True, eq=False)
class Association:
    """One scan's association: the method, each return's decision, the joint D^2 of the pairing,
    JCBB's nodes and whether its budget ran out (the scan then fell back to nearest neighbour),
    the gates (probabilities and chi-square thresholds), the tentative landmarks confirmed or
    dropped after it and the confirmed landmarks then in the map.

    ``gate_ids``, ``gate_centres`` (g, 2) and ``gate_covariances`` (g, 2, 2) describe, for each
    landmark some return was judged against, the world region its gate covers: the landmark
    positions whose predicted return passes the gate, (l - l_j)^T G_j^-1 (l - l_j) < threshold with
    G_j = H_l^-1 C_j H_l^-T (C_j = H_j P H_j^T + Q, at the prediction).
    """

    method: str
    returns: tuple[Return, ...]
    gate: float
    new_landmark_gate: float
    gate_threshold: float
    new_landmark_threshold: float
    joint_d2: float = float("nan")
    nodes: int = 0
    budget_spent: bool = False
    confirmed: tuple[int, ...] = ()
    dropped: tuple[int, ...] = ()
    labelled: bool = False  # the returns' sources are known, so the verdicts are
    map_landmarks: int = 0
    gate_ids: tuple[int, ...] = ()
    gate_centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    gate_covariances: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)), repr=False)
    scan: Measurement | None = field(default=None, repr=False)  # the returns as the data gave them

    def counts(self) -> Counter:
        """How many returns had each verdict (empty without truth)."""
        return Counter(r.verdict for r in self.returns if r.verdict is not None)


@dataclass
class Tally:
    """Verdicts and JCBB nodes summed over a run; precision and recall of the pairings."""

    verdicts: Counter = field(default_factory=Counter)
    method: str = ""
    scans: int = 0
    nodes: int = 0
    budget_spent: int = 0
    dropped: int = 0
    labelled: bool = False
    seen: Counter = field(default_factory=Counter)  # the returns from each true landmark
    map_landmarks: int = 0  # confirmed, after the last scan

    def add(self, association: Association) -> None:
        self.verdicts.update(association.counts())
        self.method = association.method
        self.seen.update(r.source for r in association.returns if r.source is not None)
        self.map_landmarks = association.map_landmarks
        self.scans += 1
        self.nodes += association.nodes
        self.budget_spent += association.budget_spent
        self.dropped += len(association.dropped)
        self.labelled = self.labelled or association.labelled

    @property
    def precision(self) -> float:
        """Correct pairings over all pairings made (NaN when none was)."""
        v = self.verdicts
        made = v["correct"] + v["wrong"] + v["spurious"]
        return v["correct"] / made if made else float("nan")

    @property
    def recall(self) -> float:
        """Correct pairings over the returns of mapped landmarks (NaN when there was none)."""
        v = self.verdicts
        due = v["correct"] + v["wrong"] + v["missed"] + v["duplicate"]
        return v["correct"] / due if due else float("nan")

    def as_dict(self) -> dict[str, object]:
        """The JSON ``association`` object: the counts, precision and recall (None without truth)."""
        labelled = self.labelled

        def share(value: float) -> float | None:
            return value if labelled and not math.isnan(value) else None

        return {
            "method": self.method,
            "scans": self.scans,
            "map_landmarks": self.map_landmarks,
            "true_landmarks_seen": len(self.seen) if labelled else None,
            "verdicts": {name: self.verdicts[name] for name in VERDICTS} if labelled else None,
            "precision": share(self.precision),
            "recall": share(self.recall),
            "jcbb_nodes": self.nodes,
            "budget_spent": self.budget_spent,
            "tentative_dropped": self.dropped,
        }
