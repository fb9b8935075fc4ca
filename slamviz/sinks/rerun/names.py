"""Where landmark names go in a world view: beside each landmark's ellipse, never on it, and only
where a name fits without covering another.

Rerun draws a label centred below its point (``DROP``), and the point is placed in world units, so
a name's box is estimated in world units from the view's span: ``CHARACTER`` of it per letter and ``HEIGHT`` tall
(the viewer's text at the figures' zoom on a view about 700 pixels across). Each name tries the
four sides of its ellipse's bounding box (right, left, above, below) and takes the first whose
box meets no name already placed and holds no other landmark's mean; a name with no free side is
left out, so a crowded map shows fewer names, never a carpet of them.
"""

from __future__ import annotations

import numpy as np

from slamviz.core.numerics import Matrix

CHARACTER, HEIGHT, PAD = 0.016, 0.032, 0.008  # a letter's width, a name's height, its box's margin: shares of the span
GAP = 0.01  # between an ellipse's extent and its name, a share of the span
DROP = 0.027  # Rerun draws a label below its point, centred: the point sits this far above the name's centre


def extents(variances: Matrix, sigma: float) -> Matrix:
    """The half sides (n, 2) of each ``sigma`` ellipse's bounding box, from each landmark's
    (P_xx, P_yy): sigma sqrt(P_xx), sigma sqrt(P_yy)."""
    return sigma * np.sqrt(np.clip(np.asarray(variances, dtype=np.float64).reshape(-1, 2), 0.0, None))


def name_box(label: str, span: float) -> np.ndarray:
    """A name's half width and half height in world units."""
    return np.array([(CHARACTER * len(label) + 2 * PAD) * span / 2, (HEIGHT + 2 * PAD) * span / 2])


SIDES = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.float64)  # right, left, above, below
BELOW_FIRST = SIDES[[3, 0, 1, 2]]  # the truth's names: below their crosses, the estimates' beside theirs


def name_boxes(points: Matrix, labels: list[str], span: float) -> Matrix:
    """The boxes (n, 4: x0, y0, x1, y1) of names drawn at ``points`` (as ``place`` returns them)."""
    centres = np.asarray(points, dtype=np.float64).reshape(-1, 2) - [0.0, DROP * span]
    halves = _half_boxes(labels, span)
    return np.hstack([centres - halves, centres + halves])


def _half_boxes(labels: list[str], span: float) -> Matrix:
    """Each name's half width and half height (n, 2), ``name_box``."""
    return np.array([name_box(label, span) for label in labels]).reshape(-1, 2)


def place(means: Matrix, half_sides: Matrix, labels: list[str], span: float, sides: Matrix = SIDES,
          others: Matrix | None = None, taken: Matrix | None = None) -> tuple[Matrix, list[str]]:
    """(points, labels) of the names that fit: each beside its ellipse (``half_sides`` of its
    bounding box), its box clear of the names placed before it, of ``taken`` (the boxes of names
    already in the view: the truth's) and of the other landmarks' means (``others``: those of
    landmarks not named, a big map's unobserved ones); a name's point is ``DROP`` above its box's
    centre, where Rerun then draws it. Every name's candidate boxes are tried against the means
    at once (only those near the candidates: ``_within``); only the test against the names placed
    before it goes name by name."""
    means = np.asarray(means, dtype=np.float64).reshape(-1, 2)
    half_sides = np.asarray(half_sides, dtype=np.float64).reshape(-1, 2)
    half = _half_boxes(labels, span)
    candidates = means[:, None] + sides * (half_sides + GAP * span + half)[:, None]  # (n, sides, 2)
    boxes = np.concatenate([candidates - half[:, None], candidates + half[:, None]], axis=2)  # x0, y0, x1, y1
    points = means if others is None else np.vstack([means, _within(boxes, others)])
    clear = ~_holds_another(boxes, points)  # (n, sides): name j's own mean is points[j]
    taken = np.empty((0, 4)) if taken is None else _meeting(np.asarray(taken, dtype=np.float64).reshape(-1, 4), boxes)
    placed = np.vstack([taken, np.empty((len(labels), 4))])
    chosen, kept = [], []
    for j, label in enumerate(labels):
        free = clear[j] & ~_overlaps(boxes[j], placed[: len(taken) + len(kept)]).any(axis=1)
        if free.any():
            k = int(np.argmax(free))
            placed[len(taken) + len(kept)] = boxes[j, k]
            chosen.append(candidates[j, k])
            kept.append(label)
    return np.array(chosen).reshape(-1, 2) + [0.0, DROP * span], kept


def _within(boxes: np.ndarray, points: Matrix) -> np.ndarray:
    """The ``points`` (m, 2) inside the box round all of ``boxes`` (..., 4): the only ones a box can hold
    (a 1000-landmark map's 20 names are tested against the few means near the robot, not all)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    low, high = _round(boxes)
    return points[((low <= points) & (points <= high)).all(axis=1)]


def _meeting(taken: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The ``taken`` boxes (m, 4) that meet the box round all of ``boxes``: the only ones a
    candidate can overlap (a city's thousands of truth names, against the few near the robot)."""
    low, high = _round(boxes)
    return taken[((taken[:, :2] < high) & (low < taken[:, 2:])).all(axis=1)]


def _round(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lower and upper corners of the box round all of ``boxes`` (..., 4); of none, an empty one."""
    flat = boxes.reshape(-1, 4)
    return flat[:, :2].min(axis=0, initial=np.inf), flat[:, 2:].max(axis=0, initial=-np.inf)


def _holds_another(boxes: np.ndarray, points: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(n, sides): whether box ``boxes[j, s]`` holds a point of ``points`` other than point j,
    ``chunk`` names at a time (a 2000-cross truth: 4 x 2000 tests each)."""
    n, count = boxes.shape[:2], len(points)
    out = np.empty(n, dtype=bool)
    for start in range(0, n[0], chunk):
        block = boxes[start : start + chunk]
        held = _holds(block.reshape(-1, 4), points).reshape(len(block), n[1], count)
        own = np.arange(start, start + len(block))
        held[np.arange(len(block)), :, own] = False
        out[start : start + len(block)] = held.any(axis=2)
    return out


def _overlaps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)): whether box a_i (x0, y0, x1, y1) overlaps box b_k."""
    return ((a[:, None, 0] < b[None, :, 2]) & (b[None, :, 0] < a[:, None, 2])
            & (a[:, None, 1] < b[None, :, 3]) & (b[None, :, 1] < a[:, None, 3]))


def _holds(boxes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(len(boxes), len(points)): whether each box holds each point."""
    return ((boxes[:, None, 0] <= points[None, :, 0]) & (points[None, :, 0] <= boxes[:, None, 2])
            & (boxes[:, None, 1] <= points[None, :, 1]) & (points[None, :, 1] <= boxes[:, None, 3]))
