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
#: A name's size in pixels where SIDE is drawn across SIDE_PX (a figure's heatmap): each
#: character's width with the label chip's padding, and its height, each with a gap to the next.
SIDE_PX, CHAR_PX, CHIP_PX, NAME_HEIGHT_PX = 520.0, 8.0, 14.0, 22.0
#: Cells narrower than this (at SIDE_PX) are said to be in the title: a fine pattern of opposite
#: signs (Victoria Park's x and y correlations) blends, on any smaller display, into colours that
#: are not on the bar (yellow and cyan into green).
MIN_CELL_PX = 3.0
FINE_CELLS = " · cells under 3 px: zoom in (opposite signs side by side blend to green)"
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
    _log_scale(log, base, largest, title + (FINE_CELLS if SIDE_PX / max(m, 1) < MIN_CELL_PX else ""), log_scale)


def _log_names(log, base: str, names: list[str], every: int, cell: float) -> None:
    """The states' names on both axes and the lines between the pose's block and each landmark's."""
    rows = _named(names, every, cell, lambda text: NAME_HEIGHT_PX)
    columns = _named(names, every, cell, lambda text: len(text) * CHAR_PX + CHIP_PX)
    for part, (starts, text) in (("rows", rows), ("columns", columns)):
        at = _middles(starts, every, cell)
        gap = np.full(len(at), -LABEL_GAP)
        where = np.c_[gap, at] if part == "rows" else np.c_[at, gap - LABEL_GAP]  # names above the top row
        where[:, 1] -= LABEL_DROP
        log(f"{base}/{part}", rr.Points2D(where, labels=text, radii=0.01, colors=LABEL_COLOR))
    edges = np.array([s / every for s in rows[0] if s >= 3]) * cell
    lines = [[[0.0, e], [SIDE, e]] for e in edges] + [[[e, 0.0], [e, SIDE]] for e in edges]
    log(f"{base}/blocks", rr.LineStrips2D(np.array(lines).reshape(-1, 2, 2), colors=LINE, radii=rr.Radius.ui_points(0.5)))


def _middles(starts: list[int], every: int, cell: float) -> np.ndarray:
    """Where each named block's middle lies along an axis, in view units: a landmark's two
    states, or one pose state (the pose's y, when it stands for the whole pose)."""
    return np.array([(s + (2 if s >= 3 else 1) / 2) / every for s in starts]) * cell


def _named(names: list[str], every: int, cell: float, size_px) -> tuple[list[int], list[str]]:
    """(state index, name) of what an axis names: x, y, θ and each landmark (L<id>) while every
    name fits beside the next (``size_px(name)``, its extent along the axis, at SIDE_PX); else the
    pose as one "pose" and every k-th landmark, the fewest k that keep the names apart, with none
    so near the pose that they would cover its name."""
    unit_px = SIDE_PX / SIDE
    landmarks = list(range(3, len(names), 2))
    text = [names[s].split(".")[0] for s in landmarks]
    widest = max((size_px(t) for t in ["pose", *text]), default=0.0) / unit_px
    spacing = 2 * cell / every  # between two landmarks' middles, in view units
    if spacing >= widest and cell / every >= size_px("θ") / unit_px:
        return [0, 1, 2, *landmarks], ["x", "y", "θ", *text]
    k = max(1, int(np.ceil(widest / spacing)))
    pose = _middles([1], every, cell)[0]
    kept = [i for i in range(0, len(landmarks), k)
            if _middles([landmarks[i]], every, cell)[0] - pose >= (size_px("pose") + size_px(text[i])) / 2 / unit_px]
    return [1, *(landmarks[i] for i in kept)], ["pose", *(text[i] for i in kept)]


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
