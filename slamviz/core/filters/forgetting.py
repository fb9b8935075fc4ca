"""Marginalisation as the robot moves on: landmarks removed from the state, rows and columns.

In covariance form deleting a landmark's rows and columns of P is its exact marginal (the Schur
complement of the information form, ALGORITHMS.md). A forgotten landmark is never put back from its
old estimate, which would count its information twice: seen again, it is a new landmark. With a
bound on the landmarks kept, memory and the cost of a step are bounded whatever the world's size.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from slamviz.core.filters.layer import Layer
from slamviz.core.filters.protocol import Correction, Filter, Forgetting, anchors
from slamviz.core.records import Measurement
from slamviz.core.steps import UpdateStep

#: With a bound of N landmarks, forgetting runs when the state holds more than N and leaves 90% of
#: N: each removal copies what is kept, so it runs about once every N/10 new landmarks, not each step.
AFTER_BOUND = 0.9
#: Landmarks beyond the distance are forgotten once there are this share of the map of them (or
#: at least one): a few at a time would copy the state at every step.
BEYOND_SHARE = 0.05


class Forgetful(Layer):
    """``engine`` with the landmarks ``forgetting`` says removed after each update; the step says
    which (``UpdateStep.forgotten``), and ``forgotten`` keeps where each was when it went. A
    landmark not yet placed (an anchor, ``models.anchored``: it takes a landmark's room in the
    state) counts against the bound and is forgotten like the others, by where it was first seen
    from; it had no place, so its id goes to ``unplaced_forgotten`` instead."""

    def __init__(self, engine: Filter, forgetting: Forgetting) -> None:
        super().__init__(engine)
        self.forgetting = forgetting
        self.last_seen: dict[int, int] = {}  # landmark -> the update that last observed it
        self.forgotten: dict[int, np.ndarray] = {}  # landmark -> its mean when it was forgotten
        self.unplaced_forgotten: set[int] = set()  # landmarks forgotten while anchors, before they were points
        self._updates = 0

    def __repr__(self) -> str:
        return f"Forgetful({self.engine!r}, forgotten={len(self.forgotten)})"

    def update(self, measurement: Measurement, on_correction: Correction | None = None) -> UpdateStep:
        step = self.engine.update(measurement, on_correction)
        self._updates += 1
        for j in step.record.landmark_ids:
            self.last_seen[j] = self._updates
        if gone := self.choose():
            means = dict(zip(self.landmark_ids, self.landmark_means()))
            for j in gone:
                if j in means:
                    self.forgotten[j] = means[j].copy()
                else:
                    self.unplaced_forgotten.add(j)
                self.last_seen.pop(j, None)
            self.forget(gone)
            step = dataclasses.replace(step, forgotten=tuple(j for j in gone if j in means))
        return step

    def choose(self) -> list[int]:
        """The landmarks to forget now (the anchors too, where they were first seen from): beyond
        the distance (once there are enough of them), and over the bound the least recently seen,
        the farthest first among equals."""
        waiting = anchors(self.engine)
        ids = self.landmark_ids + tuple(waiting)
        if not ids:
            return []
        where = np.vstack([self.landmark_means(), *(origin[None] for origin, _ in waiting.values())])
        distance = np.hypot(*(where - self.pose_belief().mean[:2]).T)
        gone: set[int] = set()
        if (beyond := self.forgetting.beyond) is not None:
            far = [j for j, d in zip(ids, distance) if d > beyond]
            if len(far) >= max(1, BEYOND_SHARE * len(ids)):
                gone.update(far)
        if (most := self.forgetting.most) is not None and len(ids) - len(gone) > most:
            far = dict(zip(ids, distance))
            order = sorted((j for j in ids if j not in gone), key=lambda j: (self.last_seen.get(j, 0), -far[j]))
            kept = max(1, int(AFTER_BOUND * most))  # a bound of 1 keeps 1, not int(0.9) = 0
            gone.update(order[: len(ids) - len(gone) - kept])
        return [j for j in ids if j in gone]
