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

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import rerun as rr

from slamviz.core.numerics import Matrix
from slamviz.sinks.rerun.heatmap import pooled, pooling

SIDE = 100.0  # the cells' square, in view units
DECADES = 4
#: A name's size in pixels where SIDE is drawn across SIDE_PX (a figure's heatmap): each
#: character's width with the label chip's padding, and its height, each with a gap to the next.
SIDE_PX, CHAR_PX, CHIP_PX, NAME_HEIGHT_PX = 520.0, 10.0, 18.0, 26.0
#: The narrowest a drawn cell is (at SIDE_PX): past MAX_CELLS a side, cells are pooled by whole
#: landmarks (``drawable``). Victoria Park's 305 states at 1.7 px a cell showed x and y correlations
#: of opposite signs side by side, which any smaller display blends into green, off the bar.
MIN_CELL_PX = 3.0
MAX_CELLS = int(SIDE_PX // MIN_CELL_PX)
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


class Out(Protocol):
    """Where a heatmap goes (a ``Recorder``): ``log`` an archetype now; ``gather`` a row of one
    at the step being logged, its fields as batches, sent with the next columns."""

    def log(self, path: str, archetype: object) -> None: ...

    def gather(self, path: str, kind: type, **fields: Sequence) -> None: ...


class Immediate:
    """An ``Out`` that logs every row at once, at the stream's time, through ``log(path, archetype)``."""

    def __init__(self, log: Callable[[str, object], None]) -> None:
        self.log = log

    def gather(self, path: str, kind: type, **fields: Sequence) -> None:
        self.log(path, kind.from_fields(**fields))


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


def drawable(M: Matrix, b: int) -> tuple[Matrix, int]:
    """(M as drawn, the landmarks each drawn cell holds: 0 for one state a cell) for ``M`` logged
    with ``b`` landmarks a cell (``heatmap.pooling``): M itself while it has at most MAX_CELLS a
    side, else pooled by whole landmarks (``heatmap.pooled``) to at most MAX_CELLS."""
    if len(M) <= MAX_CELLS:
        return M, b
    if b == 0:
        c = pooling(len(M), MAX_CELLS)
        return pooled(M, 3, 2 * c), c
    c = -(-(len(M) - 1) // (MAX_CELLS - 1))
    return pooled(M, 1, c), b * c


def log_heatmap(
    out: Out, path: str, M: Matrix, names: list[str], b: int, title: str, log_scale: bool, drawn: dict[str, object],
    at_least: float = 0.0,
) -> None:
    """Draw ``M`` (its cells ``b`` landmarks each, 0: one state each; pooled further by ``drawable``)
    at ``heatmaps/<path>/`` through ``out`` (what changes at every step gathered, the rest logged);
    ``names`` are the states' names (x, y, theta, L<id>.x, ...), ``title`` heads the
    colour bar. ``drawn`` remembers what each entity last showed (the caller keeps it from step to
    step): the parts that change only with the state's names (the names, the block lines, the
    cells' size) or never (the colour bar) are logged again only when they change, and the viewer's
    latest-at shows them at the steps between. ``at_least``: the colour scale's top is never below
    it (a difference within a tolerance stays grey instead of filling the scale)."""
    M, per_cell = drawable(np.asarray(M, dtype=np.float64), b)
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

    layout = (m, per_cell, tuple(names))
    if changed("layout", layout):
        out.log(f"{base}/cells", rr.Transform3D(scale=[cell, cell, 1.0]))
        _log_names(out.log, base, names, per_cell, cell)
    rgb = rr.components.ImageFormat(width=m, height=m, color_model="RGB", channel_datatype="U8")
    out.gather(f"{base}/cells", rr.Image, buffer=[colors(u).tobytes()], format=[rgb])
    if changed("bar", True):
        out.log(f"{base}/scale/bar", rr.Transform3D(translation=[BAR[0], 0.0, 0.0], scale=[BAR[1], SIDE / 256, 1.0]))
        out.log(f"{base}/scale/bar", rr.Image(colors(np.linspace(1.0, -1.0, 256)[:, None])))
    _log_scale(out, base, largest, title, log_scale)


def _log_names(log, base: str, names: list[str], per_cell: int, cell: float) -> None:
    """The states' names on both axes and the lines between the pose's block and each landmark's."""
    pose, marks = _slots(names, per_cell, cell)
    rows = _named(pose, marks, per_cell == 0, lambda text: NAME_HEIGHT_PX)
    columns = _named(pose, marks, per_cell == 0, lambda text: len(text) * CHAR_PX + CHIP_PX)
    for part, slots in (("rows", rows), ("columns", columns)):
        at = np.array([middle for middle, _, _ in slots])
        gap = np.full(len(at), -LABEL_GAP)
        where = np.c_[gap, at] if part == "rows" else np.c_[at, gap - LABEL_GAP]  # names above the top row
        where[:, 1] -= LABEL_DROP
        log(f"{base}/{part}", rr.Points2D(where, labels=[text for _, text, _ in slots], radii=0.01, colors=LABEL_COLOR))
    edges = [start for _, text, start in rows if text not in POSE_NAMES]
    lines = [[[0.0, e], [SIDE, e]] for e in edges] + [[[e, 0.0], [e, SIDE]] for e in edges]
    log(f"{base}/blocks", rr.LineStrips2D(np.array(lines).reshape(-1, 2, 2), colors=LINE, radii=rr.Radius.ui_points(0.5)))


POSE_NAMES = ("x", "y", "θ", "pose")
Slot = tuple[float, str, float]  # along an axis, in view units: a block's middle, its name, where it starts


def _slots(names: list[str], per_cell: int, cell: float) -> tuple[list[Slot], list[Slot]]:
    """The pose's states and the landmarks' blocks along an axis: x, y, θ and each landmark's
    two states while a state has a cell (``per_cell`` 0); else "pose" and each drawn cell of
    ``per_cell`` landmarks, named by its first."""
    if per_cell == 0:
        pose = [((s + 0.5) * cell, name, s * cell) for s, name in enumerate(["x", "y", "θ"])]
        marks = [((s + 1) * cell, names[s].split(".")[0], s * cell) for s in range(3, len(names), 2)]
        return pose, marks
    cells = -(-((len(names) - 3) // 2) // per_cell)
    marks = [((i + 1.5) * cell, names[3 + 2 * i * per_cell].split(".")[0], (i + 1) * cell) for i in range(cells)]
    return [(0.5 * cell, "pose", 0.0)], marks


def _named(pose: list[Slot], marks: list[Slot], per_state: bool, size_px) -> list[Slot]:
    """What an axis names: x, y, θ and every landmark while each name fits beside the next
    (``size_px(name)``, its extent along the axis, at SIDE_PX); else the pose as one "pose" and
    every k-th landmark block or cell, the fewest k that keep the names apart, with none so near
    the pose that it would cover its name."""
    unit_px = SIDE_PX / SIDE
    widest = max(size_px(text) for _, text, _ in [(0.0, "pose", 0.0), *marks]) / unit_px
    spacing = marks[1][0] - marks[0][0] if len(marks) > 1 else float("inf")
    if per_state and spacing >= widest and pose[1][0] - pose[0][0] >= size_px("θ") / unit_px:
        return [*pose, *marks]
    whole = (pose[len(pose) // 2][0], "pose", 0.0)  # the pose's middle state
    k = max(1, int(np.ceil(widest / spacing)))
    clear = [m for m in marks[::k] if m[0] - whole[0] >= (size_px("pose") + size_px(m[1])) / 2 / unit_px]
    return [whole, *clear]


def _log_scale(out: Out, base: str, largest: float, title: str, log_scale: bool) -> None:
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
    out.gather(f"{base}/scale/ticks", rr.Points2D, positions=points, labels=[*labels, title], radii=[0.01], colors=[LABEL_COLOR])


def _spaced(y: np.ndarray) -> list[int]:
    """The ticks (indices into ``y``, top first) kept so that no two numbers are nearer than
    TICK_SPACING: the ends and 0 first, then the others where they fit."""
    middle = len(y) // 2
    kept: list[int] = []
    for i in [0, len(y) - 1, middle, *range(1, len(y) - 1)]:
        if i not in kept and all(abs(y[i] - y[k]) >= TICK_SPACING for k in kept):
            kept.append(i)
    return sorted(kept)
