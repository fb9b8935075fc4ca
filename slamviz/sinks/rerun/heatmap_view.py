"""A heatmap that reads on its own: the matrix as colour cells, its states named on both axes,
lines between the pose block and each landmark's, and a colour bar with its numbers.

Everything is drawn in a square of SIDE units whatever the matrix's size, so the view's bounds
never change. P spans many decades (a new landmark's variance can be 10^4 times the rest), so it
is coloured on a signed log scale over DECADES decades below its largest |entry|: sign(v)
log(1 + |v| / t) / log(1 + max / t), t = max 10^-DECADES; the correlations linearly on [-1, 1].
Entities under ``heatmaps/<name>/``: ``cells`` (Image, RGB), ``rows``, ``columns`` (Points2D
labels), ``blocks`` (LineStrips2D), ``scale/bar`` (Image), ``scale/ticks`` (Points2D labels).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.numerics import Matrix

SIDE = 100.0  # the cells' square, in view units
DECADES = 4
MAX_ROWS, MAX_COLUMNS = 24, 12  # names per axis: past that, every k-th landmark's (names are wider than tall)
#: The diverging colours at -1, 0 and +1 (cyan, dark grey, yellow: the viewer's own CyanToYellow ends).
ANCHORS = np.array([[0, 190, 255], [38, 38, 38], [255, 220, 0]], dtype=np.float64)
LINE = (120, 120, 120, 160)
BAR = (104.0, 5.0)  # the colour bar's left edge and width
LABEL_COLOR = (220, 220, 220)
LABEL_GAP = 4.0  # view units between the cells and their names
#: Rerun draws a label below its point, centred: at the heatmap view's bounds a label's centre
#: lies this many view units below the point, so every label's point is set this much above.
LABEL_DROP = 3.5
TICK_SPACING = 7.0  # the least distance between two colour-bar numbers, in view units


def symlog(M: Matrix, largest: float) -> Matrix:
    """M's entries on the signed log scale in [-1, 1] (module docstring)."""
    t = largest * 10.0**-DECADES if largest > 0 else 1.0
    return np.sign(M) * np.log1p(np.abs(M) / t) / np.log1p(largest / t if largest > 0 else 1.0)


def colors(u: Matrix) -> np.ndarray:
    """RGB (uint8) of values u in [-1, 1]: between the anchors, linearly in each channel."""
    u = np.clip(u, -1.0, 1.0)
    out = np.empty((*u.shape, 3), dtype=np.uint8)
    for c in range(3):
        out[..., c] = np.interp(u, [-1.0, 0.0, 1.0], ANCHORS[:, c]).round()
    return out


def log_heatmap(
    log, path: str, M: Matrix, names: list[str], every: int, title: str, log_scale: bool, drawn: dict[str, object],
    at_least: float = 0.0,
) -> None:
    """Draw ``M`` (pooled: each cell ``every`` states) at ``heatmaps/<path>/`` through ``log(path,
    archetype)``; ``names`` are the states' names (x, y, theta, L<id>.x, ...), ``title`` heads the
    colour bar. ``drawn`` remembers what each entity last showed (the caller keeps it from step to
    step): the parts that change only with the state's names (the names, the block lines, the
    cells' size) or never (the colour bar) are logged again only when they change, and the viewer's
    latest-at shows them at the steps between. ``at_least``: the colour scale's top is never below
    it (a difference within a tolerance stays grey instead of filling the scale)."""
    M = np.asarray(M, dtype=np.float64)
    m = len(M)
    cell = SIDE / max(m, 1)
    largest = max(float(np.abs(M).max()) if M.size else 0.0, at_least)
    u = symlog(M, largest) if log_scale else M
    base = f"heatmaps/{path}"

    def changed(part: str, key: object) -> bool:
        """Whether ``part`` must be logged: what it shows (``key``) is not what it showed last."""
        if drawn.get((base, part)) == key:
            return False
        drawn[(base, part)] = key
        return True

    layout = (m, every, tuple(names))
    if changed("layout", layout):
        log(f"{base}/cells", rr.Transform3D(scale=[cell, cell, 1.0]))
        _log_names(log, base, names, every, cell)
    log(f"{base}/cells", rr.Image(colors(u)))
    if changed("bar", True):
        log(f"{base}/scale/bar", rr.Transform3D(translation=[BAR[0], 0.0, 0.0], scale=[BAR[1], SIDE / 256, 1.0]))
        log(f"{base}/scale/bar", rr.Image(colors(np.linspace(1.0, -1.0, 256)[:, None])))
    _log_scale(log, base, largest, title, log_scale)


def _log_names(log, base: str, names: list[str], every: int, cell: float) -> None:
    """The states' names on both axes and the lines between the pose's block and each landmark's."""
    rows, columns = _named(names, MAX_ROWS), _named(names, MAX_COLUMNS)
    for part, (starts, text) in (("rows", rows), ("columns", columns)):
        at = np.array([(s + (2 if s >= 3 else 1) / 2) / every for s in starts]) * cell  # a block's middle
        gap = np.full(len(at), -LABEL_GAP)
        where = np.c_[gap, at] if part == "rows" else np.c_[at, gap - LABEL_GAP]  # names above the top row
        where[:, 1] -= LABEL_DROP
        log(f"{base}/{part}", rr.Points2D(where, labels=text, radii=0.01, colors=LABEL_COLOR))
    edges = np.array([s / every for s in rows[0] if s >= 3]) * cell
    lines = [[[0.0, e], [SIDE, e]] for e in edges] + [[[e, 0.0], [e, SIDE]] for e in edges]
    log(f"{base}/blocks", rr.LineStrips2D(np.array(lines).reshape(-1, 2, 2), colors=LINE, radii=rr.Radius.ui_points(0.5)))


def _named(names: list[str], most: int) -> tuple[list[int], list[str]]:
    """(state index, name) of what an axis names: x, y, θ and each landmark (L<id>), every k-th
    landmark past ``most`` names; the pose as one "pose" past ``most`` landmarks."""
    landmarks = list(range(3, len(names), 2))
    landmarks = landmarks[:: max(1, -(-len(landmarks) // most))]
    text = [names[s].split(".")[0] for s in landmarks]
    if len(landmarks) > most // 2:
        return [1, *landmarks], ["pose", *text]
    return [0, 1, 2, *landmarks], ["x", "y", "θ", *text]


def _log_scale(log, base: str, largest: float, title: str, log_scale: bool) -> None:
    """The colour bar's numbers (the bar itself, +1 at the top, never changes); the title under the cells."""
    left, width = BAR
    if log_scale:
        values = [largest * 10.0**-k for k in range(0, DECADES + 1, 2)]  # every other decade
        values = [*values, 0.0, *(-v for v in reversed(values))]
        where = symlog(np.array(values), largest)
    else:
        values = [1.0, 0.5, 0.0, -0.5, -1.0]
        where = np.array(values)
    y = (1.0 - where) / 2.0 * SIDE
    keep = _spaced(y)
    labels = [f"{values[i]:.2g}" for i in keep]
    points = np.c_[np.full(len(keep), left + width + 1.0), y[keep]]
    points = np.vstack([points, [SIDE / 2, SIDE + 1.5 * LABEL_GAP]])
    points[:, 1] -= LABEL_DROP
    log(f"{base}/scale/ticks", rr.Points2D(points, labels=[*labels, title], radii=0.01, colors=LABEL_COLOR))


def _spaced(y: np.ndarray) -> list[int]:
    """The ticks (indices into ``y``, top first) kept so that no two numbers are nearer than
    TICK_SPACING: the ends and 0 first, then the others where they fit."""
    middle = len(y) // 2
    kept: list[int] = []
    for i in [0, len(y) - 1, middle, *range(1, len(y) - 1)]:
        if i not in kept and all(abs(y[i] - y[k]) >= TICK_SPACING for k in kept):
            kept.append(i)
    return sorted(kept)
