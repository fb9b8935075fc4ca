"""The world views' legend: every colour they use, a sample stroke beside its words, drawn once
into an image (Pillow: the viewer centres a point's label on it, so strokes and words could not
be set side by side with entities) and logged static at ``legend`` for a view of its own."""

from __future__ import annotations

import numpy as np
import rerun as rr

from slamviz.core.filters import FilterConfig, association_method
from slamviz.core.models import Models
from slamviz.core.models.anchored import Anchoring
from slamviz.core.records import Dataset
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.association import COLORS, GATE

#: (colour, words) of what every play recording draws.
ALWAYS = [
    (style.PREDICTED, "pose ellipse after a predict"),
    (style.UPDATED, "pose ellipse after an update"),
    (style.NEW_LANDMARK, "landmark ellipse, not yet updated"),
    (style.UPDATED_LANDMARK, "landmark ellipse, updated"),
    (style.ESTIMATE, "estimate: pose, heading, landmarks"),
    (style.TRAJECTORY, "estimated trajectory"),
    (style.DEAD_RECKONING, "dead reckoning (controls alone)"),
]
TRUTH = [(style.TRUTH, "true landmarks (crosses)"), (style.TRUTH_ERROR, "estimate to its true landmark")]
POSE_TRUTH = [(style.TRUE_POSE, "true pose and path")]
SCALE = [(style.REGION, "region (compressed form)"), (style.DIM, "landmarks outside the region"),
         (style.FORGOTTEN, "forgotten landmarks")]
ROW, FONT, STROKE = 40, 26, 56  # pixels: a row's height, the text's size, a stroke's length
BACKGROUND, TEXT = (13, 13, 13), (225, 225, 225)


def legend_entries(
    truth: bool, pose_truth: bool, association: dict[str, tuple] | None, scale: bool, models: Models
) -> list[tuple]:
    """What this recording's world views use, in the legend's order (a measurement drawn as the
    ``models`` draw it: ``Models.sighting``)."""
    entries = [*ALWAYS, (style.RAY, models.sighting)]
    entries += [(style.PENDING, "first ray of a landmark not yet placed")] if isinstance(models.measurement, Anchoring) else []
    entries += TRUTH if truth else []
    entries += POSE_TRUTH if pose_truth else []
    if association:
        entries += [(color, f"return: {verdict}") for verdict, color in association.items()]
        entries += [(association["wrong"], "crossed line: a wrong or clutter pairing"),
                    (GATE, "gate: where a landmark's return may fall")]
    entries += SCALE if scale else []
    return entries


def play_legend(dataset: Dataset, config: FilterConfig, models: Models, smoother_every: int | None = None) -> list[tuple]:
    """``legend_entries`` of play's recording of ``dataset`` under ``config``; with
    ``smoother_every``, ``play --smoother``'s entry (its path and map drawn every so many steps)."""
    associated = COLORS if association_method(dataset, config) != "known" else None
    pose_truth = dataset.truth is not None and dataset.truth.poses is not None
    entries = legend_entries(dataset.truth is not None, pose_truth, associated, config.at_scale, models)
    if smoother_every is None:
        return entries
    cadence = "each step" if smoother_every == 1 else f"every {smoother_every} steps"
    return [*entries, (style.SMOOTHER, f"smoother (ISAM2), its map {cadence}")]


def legend_image(entries: list[tuple]) -> np.ndarray:
    """An RGB image (h, w, 3): a row per entry, its stroke (translucent colours as drawn on the
    dark background) and its words."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=FONT)
    width = STROKE + 36 + int(max(font.getlength(words) for _, words in entries))
    image = Image.new("RGB", (width, ROW * len(entries) + ROW // 2), BACKGROUND)
    draw = ImageDraw.Draw(image)
    for i, (color, words) in enumerate(entries):
        y = ROW // 2 + i * ROW
        alpha = color[3] / 255 if len(color) == 4 else 1.0
        shown = tuple(int(alpha * c + (1 - alpha) * b) for c, b in zip(color[:3], BACKGROUND))
        draw.line([(12, y), (12 + STROKE, y)], fill=shown, width=6)
        draw.text((STROKE + 28, y), words, fill=TEXT, font=font, anchor="lm")
    return np.asarray(image)


def log_legend(log, entries: list[tuple]) -> None:
    log("legend", rr.Image(legend_image(entries)), static=True)
