"""A city for scale (``simulate city``): streets on a grid, trees along them, a route round the
blocks driven by steering from the true pose."""

from __future__ import annotations

import math

import numpy as np

from slamviz.core.numerics import wrap
from slamviz.dataset.world import World


def city_world(
    landmarks: int, steps: int, rng: np.random.Generator, block: float = 40.0, spacing: float = 5.0,
    step_length: float = 2.0, measure_every: int = 1,
) -> World:
    """A city: streets on a square grid of ``block`` m, trees along both sides of every street (4 m
    off its centre line, every ``spacing`` m, each moved by up to 1 m), as many crossings as
    ``landmarks`` trees need. The robot drives ``step_length`` m per control toward the next
    crossing of a random route (straight on with probability 1/2, else left or right, never out of
    the city), steering from its true pose as a driver does, so its loops round blocks stay on the
    streets; a measurement after every ``measure_every`` controls."""
    side = 2
    while _trees(side, block, spacing) < landmarks:
        side += 1
    per = round(block / spacing)
    trees = []
    for a in range(side):
        for b in range(side - 1):
            for k in range(per):
                along = b * block + (k + 0.5) * spacing
                for off in (-4.0, 4.0):
                    trees += [(along, a * block + off), (a * block + off, along)]  # an east-west and a north-south street
    points = np.array(trees)[rng.permutation(len(trees))[:landmarks]] + rng.uniform(-1.0, 1.0, (landmarks, 2))
    route = _route(side, steps * step_length / block + 2, rng)
    return World(points, (), steer=_Driver(route * block, step_length), steps=steps, measure_every=measure_every)


def _trees(side: int, block: float, spacing: float) -> int:
    """Trees of a city of side x side crossings: two streets' worth of segments, both sides."""
    return 2 * side * (side - 1) * round(block / spacing) * 2


def _route(side: int, length: float, rng: np.random.Generator) -> np.ndarray:
    """Crossings (k, 2) on the grid from (0, 0) eastward: at each, straight on with probability 1/2,
    else a turn to the left or right, never out of the grid nor back."""
    here, heading = np.array([0, 0]), np.array([1, 0])
    crossings = [here.copy()]
    while len(crossings) < length:
        left = np.array([-heading[1], heading[0]])
        options = [(heading, 0.5), (left, 0.25), (-left, 0.25)]
        allowed = [(h, p) for h, p in options if ((here + h) >= 0).all() and ((here + h) < side).all()]
        weights = np.array([p for _, p in allowed])
        heading = allowed[rng.choice(len(allowed), p=weights / weights.sum())][0]
        here = here + heading
        crossings.append(here.copy())
    return np.array(crossings, dtype=np.float64)


class _Driver:
    """Steers along ``route``: each control drives ``step`` m, then turns (at most 90 degrees)
    toward the next crossing as seen from where it will be; a crossing within a step is passed to
    the next one. It follows one run (it remembers how far along the route it is)."""

    def __init__(self, route: np.ndarray, step: float) -> None:
        self.route, self.step, self.next = route, step, 1

    def __call__(self, pose: np.ndarray) -> tuple[float, float]:
        x, y, theta = (float(v) for v in pose)
        x, y = x + self.step * math.cos(theta), y + self.step * math.sin(theta)  # where the drive ends
        target = self.route[self.next]
        if math.hypot(target[0] - x, target[1] - y) < self.step and self.next < len(self.route) - 1:
            self.next += 1
            target = self.route[self.next]
        turn = float(np.clip(wrap(math.atan2(target[1] - y, target[0] - x) - theta), -np.pi / 2, np.pi / 2))
        return self.step, turn
