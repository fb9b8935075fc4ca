"""The course's visual language in shades that read on the Rerun viewer's dark background."""

from __future__ import annotations

import numpy as np
import rerun as rr

PREDICTED = (255, 90, 255)  # magenta: pose ellipse after predict
UPDATED = (90, 170, 255)  # blue: pose ellipse after update
NEW_LANDMARK = (255, 85, 85)  # red: landmark ellipse when initialised
UPDATED_LANDMARK = (90, 230, 110)  # green: landmark ellipse after an update
TRUTH = (255, 210, 40)  # gold: ground-truth landmarks
ESTIMATE = (235, 235, 235)  # landmark means and the current pose
TRAJECTORY = (190, 190, 190)
HEADING = (255, 160, 60)  # orange: the association's missed and duplicate returns
TRUE_POSE = (255, 130, 30)  # deep orange: the true pose and path (truth landmarks are gold)
TRUTH_ERROR = (255, 210, 40, 150)  # gold, translucent: from an estimate to its true landmark
REGION = (0, 200, 170, 220)  # teal: the compressed form's region (no other element is teal; gold is the truth)
DIM = (120, 120, 120, 110)  # landmarks outside the region
FORGOTTEN = (150, 150, 150)  # a hollow grey ring where a landmark was forgotten
BACKGROUND = (18, 18, 18)  # the viewer's own: a ring's hole
RAY = (120, 230, 230, 140)  # measurement rays, translucent
PENDING = (255, 85, 85, 90)  # a landmark's first ray while no second one has placed it: the new-landmark red, translucent

BAND = (150, 150, 150)  # chi-square bands and +-n sigma bounds in the metric plots
SERIES = (90, 220, 230)  # the statistic itself
#: A consistency study's curve per Jacobian choice (``filters.jacobians``), with the colour's name
#: for the plot's title: the plain EKF's in the statistic's own colour, the consistent choices'
#: apart from it, the ideal's white, the ceiling.
JACOBIANS = {
    "current": (SERIES, "cyan"), "first-estimate": ((255, 140, 50), "orange"),
    "observability-constrained": ((90, 230, 110), "green"), "ideal": ((235, 235, 235), "white"),
}
BEYOND = (255, 120, 60)  # a statistic's marks where it is off its plot's axis
#: A study's runs of one parameter share a plot, coloured by their value's rank: from blue (the
#: smallest) through white to orange (the largest), so the order reads at a glance.
RUN_SCALE = np.array([(90, 170, 255), (235, 235, 235), (255, 140, 50)], dtype=np.float64)


def run_colors(n: int) -> list[tuple[int, int, int]]:
    """``n`` colours along RUN_SCALE, smallest value first (one run: the middle, white)."""
    if n == 1:
        return [tuple(int(c) for c in RUN_SCALE[1])]
    at = np.linspace(0.0, 2.0, n)
    return [tuple(int(round(np.interp(t, [0, 1, 2], RUN_SCALE[:, c]))) for c in range(3)) for t in at]

#: Rerun's 2D draw orders by default (higher on top): line strips, points.
LINE_ORDER, POINT_ORDER = 20.0, 30.0

LINE = rr.Radius.ui_points(1.5)
THIN = rr.Radius.ui_points(1.0)
POINT = rr.Radius.ui_points(4.0)
HOLE = rr.Radius.ui_points(2.5)  # inside a POINT: a hollow marker
TRUTH_POINT = rr.Radius.ui_points(6.0)  # the batch optimum's landmarks (compare)
ARROW = rr.Radius.ui_points(2.5)  # the heading: thicker than the path it sits on
DEAD_RECKONING = (150, 120, 255, 160)  # violet, translucent: the controls integrated alone
BATCH = (255, 210, 40)  # gold, like truth: the batch optimum is the reference a filter is judged by
DIFFERENCE = (255, 85, 85, 200)  # red: from a filter's landmark to the reference's
SMOOTHER = (200, 255, 60)  # chartreuse: the smoother's pose, path, map and ellipses (no other element is chartreuse)
SMOOTHER_DARK = (130, 170, 40)  # its sigma y beside its sigma x
SMOOTHER_ELLIPSE = (200, 255, 60, 90)  # its landmark marginals, translucent: hundreds of wide ones still let the maps show
REFERENCE = (90, 220, 230, 220)  # cyan: the reference engine's path beside a student's (no other path is cyan)


def landmark_colors(updated: list[bool]) -> np.ndarray:
    """Each landmark ellipse's colour, green where ``updated`` else red, as one (k, 3) array (Rerun
    converts an array at once, a list of k tuples one by one)."""
    return np.where(np.array(updated, dtype=bool).reshape(-1, 1), UPDATED_LANDMARK, NEW_LANDMARK).astype(np.uint8)
