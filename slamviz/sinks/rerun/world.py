"""The world views' context: a metric grid with its numbers, the truth drawn as crosses above the
estimates that leave the smallest ellipse visible (with their names, where the truth names them
and they fit: ``names.place``), and the error line from each estimate to its truth.

Sizes in metres follow the world's span (the views' bounds), so that they read alike on the
course's 20 m and Victoria Park's 300 m.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.filters.protocol import anchors
from slamviz.core.models import Models
from slamviz.core.models.anchored import Anchoring
from slamviz.core.numerics import MANY, Matrix
from slamviz.core.steps import State
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.names import BELOW_FIRST, name_boxes, place

GRID_LINES = 8  # about this many lines across the span
MARK = 0.012  # a truth cross's half arm, as a share of the span
NEIGHBOUR_SHARE = 0.3  # ... and at most this share of the true landmarks' typical spacing
HEADING = 0.05  # the heading arrow's length, as a share of the span
NUMBER_INSET = 0.06  # the grid numbers' distance inside the left and bottom edges, as a share of the span
#: The narrowest a world view is drawn (px: a figure's half, the layout's History), a grid number's
#: character and the gap between two numbers there: the x numbers are thinned to fit it.
VIEW_PX, CHAR_PX, GAP_PX = 600, 8, 16
#: A figure's world view, width over height (``slamviz figures``: about 1025 x 640 px).
VIEW_ASPECT = 1.6
#: The dead-reckoned path is kept in the final frame while the extent it needs spans at most this
#: many times the estimate's and the truth's with their margin (Victoria Park's left the frame); one
#: drifting further is clipped.
DEAD_RECKONING_SHARE = 2.0
GRID = (80, 80, 80, 110)
GRID_TEXT = (150, 150, 150)
OUTLINE = (0, 0, 0, 200)
#: The truth is drawn above the estimates (their lines and points), so that the
#: estimate-against-truth picture is never hidden under the mean dots.
TRUTH_ORDER = style.POINT_ORDER + 10


def span(bounds: Matrix) -> float:
    """The larger side of [[x_min, x_max], [y_min, y_max]]."""
    return float(max(bounds[0, 1] - bounds[0, 0], bounds[1, 1] - bounds[1, 0]))


def with_margin(extent: Matrix) -> Matrix:
    """[[x_min, x_max], [y_min, y_max]] widened by 15% of the larger side and 1 m each way (as
    ``world_bounds``: room for the ellipses round the means)."""
    margin = 0.15 * float((extent[:, 1] - extent[:, 0]).max()) + 1.0
    return extent + np.array([-margin, margin])


def with_aspect(bounds: Matrix, aspect: float = VIEW_ASPECT) -> Matrix:
    """``bounds`` widened about their middle, along x or y, to ``aspect`` (width / height): a view
    of that shape then shows them without a blank band of its own, and the grid numbers set on
    their left and bottom edges sit on the view's (Victoria Park's y numbers stood mid-plot)."""
    (x0, x1), (y0, y1) = bounds
    width, height = x1 - x0, y1 - y0
    grow = np.array([max(0.0, aspect * height - width), max(0.0, width / aspect - height)]) / 2
    return np.asarray(bounds, dtype=np.float64) + np.c_[-grow, grow]


class Seen:
    """Where a run's estimate (poses, landmarks) and truth have been, and the frame that shows them."""

    def __init__(self) -> None:
        self.low, self.high = np.full(2, np.inf), np.full(2, -np.inf)
        self.reckoned: Matrix | None = None  # the dead-reckoned path's extent, where known

    def widen(self, points: Matrix) -> None:
        """The extent grown to hold ``points`` (n, 2) that are finite."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        points = points[np.isfinite(points).all(axis=1)]
        if len(points):
            self.low, self.high = np.minimum(self.low, points.min(axis=0)), np.maximum(self.high, points.max(axis=0))

    def extent(self) -> Matrix | None:
        """[[x_min, x_max], [y_min, y_max]] of what was seen, None before anything was."""
        return np.stack([self.low, self.high], axis=1) if np.isfinite(self.low).all() else None

    def frame(self) -> Matrix | None:
        """The bounds the world views show at the end: the extent, with the dead-reckoned path's
        where it stays near (``DEAD_RECKONING_SHARE``), with a margin and at the views' aspect
        (``with_aspect``)."""
        if (extent := self.extent()) is None:
            return None
        near = DEAD_RECKONING_SHARE * span(with_margin(extent))  # a lone pose's extent has a span of 0
        if self.reckoned is not None and span(union(extent, self.reckoned)) <= near:
            extent = union(extent, self.reckoned)
        return with_aspect(with_margin(extent))


def extent_of(points: Matrix) -> Matrix:
    """[[x_min, x_max], [y_min, y_max]] of ``points`` (n, 2)."""
    points = np.asarray(points, dtype=np.float64)
    return np.stack([points.min(axis=0), points.max(axis=0)], axis=1)


def bounds_of(points: Matrix) -> Matrix:
    """``with_margin`` of the extent of ``points`` (n, 2)."""
    return with_margin(extent_of(points))


def union(a: Matrix, b: Matrix) -> Matrix:
    """The bounds that hold both ``a`` and ``b``."""
    return np.stack([np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 1], b[:, 1])], axis=1)


def grid_spacing(width: float) -> float:
    """A round step (1, 2 or 5 times a power of ten) giving about GRID_LINES lines over ``width``."""
    raw = width / GRID_LINES
    power = 10.0 ** np.floor(np.log10(raw))
    return float(min((k * power for k in (1, 2, 5, 10)), key=lambda step: abs(step - raw)))


def log_grid(log, bounds: Matrix, view: Matrix | None = None, view_px: int = VIEW_PX) -> None:
    """``world/grid``: lines every round number of metres over ``bounds``, numbered along the left
    and bottom edges of ``view`` (default ``bounds``), the bounds the world views show, as many x
    numbers as keep apart across ``view_px``; none so near the right edge that it would be cut."""
    step = grid_spacing(span(bounds))
    (x0, x1), (y0, y1) = bounds
    xs = np.arange(np.ceil(x0 / step) * step, x1, step)
    ys = np.arange(np.ceil(y0 / step) * step, y1, step)
    lines = [[[x, y0], [x, y1]] for x in xs] + [[[x0, y], [x1, y]] for y in ys]
    log("world/grid", rr.LineStrips2D(np.array(lines), colors=GRID, radii=rr.Radius.ui_points(0.5)), static=True)
    view = bounds if view is None else view
    (vx0, vx1), (vy0, vy1) = view
    inside = NUMBER_INSET * span(view)  # on an edge the viewer clips them
    # The y numbers' column: the widest one's chip from the edge, with room for a figure's larger
    # text (3/4 of its width at ``view_px``; a sweep's narrow panels cut the chips at the left).
    widest = max((len(grid_number(y, step)) for y in ys), default=0) * CHAR_PX + GAP_PX
    column = max(inside, 0.75 * widest * (vx1 - vx0) / view_px)
    # Clear of the corner where the two rows of numbers meet ("-5 m" on "-5 m"; "-10 m" cut to "10 m").
    xs, ys = xs[(vx0 + 2 * column <= xs) & (xs <= vx1 - inside)], ys[(vy0 + 2 * inside <= ys) & (ys <= vy1)]
    xs = xs[np.round(xs / step) % x_number_every(xs, step, vx1 - vx0, view_px) == 0]
    where = np.vstack([np.c_[xs, np.full(len(xs), vy0 + inside)], np.c_[np.full(len(ys), vx0 + column), ys]])
    text = [grid_number(v, step) for v in (*xs, *ys)]
    log("world/grid/numbers", rr.Points2D(where, labels=text, radii=0.0, colors=GRID_TEXT, show_labels=True), static=True)


def grid_number(value: float, step: float) -> str:
    return f"{0.0 if abs(value) < step * 1e-9 else value:g} m"


def x_number_every(xs: Matrix, step: float, width: float, view_px: int = VIEW_PX) -> int:
    """Number every k-th vertical line (1, 2, 5 or 10): the fewest that keep the widest number and
    a gap inside each interval at ``view_px`` across ``width`` metres (the y numbers are stacked
    and need none; "-150 m-100 m" ran together on Victoria Park's compare)."""
    needed = max((len(grid_number(x, step)) for x in xs), default=0) * CHAR_PX + GAP_PX
    return next((k for k in (1, 2, 5) if k * step * view_px / width >= needed), 10)


def crosses(points: Matrix, arm: float) -> np.ndarray:
    """Two strokes (+) of half length ``arm`` at each point: (2 m, 2, 2)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    dx, dy = np.array([arm, 0.0]), np.array([0.0, arm])
    return np.concatenate([np.stack([points - dx, points + dx], axis=1), np.stack([points - dy, points + dy], axis=1)])


def neighbour_distance(points: Matrix, sample: int = 256, block: int = 64) -> float:
    """The median distance from a point to its nearest other one (inf for fewer than two): over
    up to ``sample`` points spread through the list, each against every point, ``block`` at a
    time (no k-d tree to import at start-up: scipy.spatial costs play 0.2-0.4 s)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) < 2:
        return float("inf")
    chosen = np.unique(np.linspace(0, len(points) - 1, min(len(points), sample)).astype(int))
    nearest = []
    for start in range(0, len(chosen), block):
        rows = chosen[start : start + block]
        d = np.linalg.norm(points[rows, None] - points[None], axis=2)
        d[np.arange(len(rows)), rows] = np.inf  # not itself
        nearest.append(d.min(axis=1))
    return float(np.median(np.concatenate(nearest)))


def log_truth_landmarks(log, positions: Matrix, names: list[str] | None, bounds: Matrix) -> Matrix:
    """The true landmarks as gold crosses on a dark outline (the smallest ellipse shows through),
    above the estimates, their points (``world/landmarks/truth``, tiny) and, when known, their
    names beside them; returns the boxes of the names drawn (``names.name_boxes``), for the
    estimates' names to keep off."""
    size = span(bounds)
    arm = min(MARK * size, NEIGHBOUR_SHARE * neighbour_distance(positions))  # a dense city: crosses apart, not a lattice
    marks = crosses(positions, arm)
    many = len(positions) > MANY
    outline, line = (rr.Radius.ui_points(1.6), rr.Radius.ui_points(0.7)) if many else (rr.Radius.ui_points(3.0), rr.Radius.ui_points(1.2))
    log("world/landmarks/truth/outline", rr.LineStrips2D(marks, colors=OUTLINE, radii=outline, draw_order=TRUTH_ORDER),
        static=True)
    log("world/landmarks/truth/cross", rr.LineStrips2D(marks, colors=style.TRUTH, radii=line, draw_order=TRUTH_ORDER + 1),
        static=True)
    log("world/landmarks/truth", rr.Points2D(positions, colors=style.TRUTH, radii=rr.Radius.ui_points(1.0),
                                             draw_order=TRUTH_ORDER + 2), static=True)
    if not names:
        return np.empty((0, 4))
    # below each cross where they fit (``names.place``): a dense world shows some, not a carpet
    where, shown = place(positions, np.full((len(positions), 2), arm), names, size, sides=BELOW_FIRST)
    log("world/landmarks/truth/names", rr.Points2D(where, labels=shown, radii=0.0, colors=style.TRUTH,
                                                   show_labels=True), static=True)
    return name_boxes(where, shown, size)


def error_lines(estimates: Matrix, truth: Matrix) -> np.ndarray:
    """A segment from each estimate to its truth: (m, 2, 2)."""
    return np.stack([np.asarray(estimates, dtype=np.float64), np.asarray(truth, dtype=np.float64)], axis=1)


def log_pending(gather, state: State, models: Models) -> None:
    """``world/landmarks/pending`` through ``gather`` (a ``Recorder``'s), for a model whose landmarks
    enter anchored (``core.models.anchored``): each landmark seen but not yet placed as the locus
    of its first sighting (a bearing's first ray), until an observation places it: why it has no
    ellipse yet. The viewer shows the latest set at every step."""
    if not isinstance(models.measurement, Anchoring):
        return
    waiting = anchors(state).values()
    strips = np.array([models.measurement.drawn(a, origin) for origin, a in waiting]) if waiting else np.zeros((0, 2, 2))
    gather("world/landmarks/pending", rr.LineStrips2D, strips=strips, colors=[style.PENDING], radii=[style.THIN])
