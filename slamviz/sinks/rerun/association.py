"""What an association decided, seen: each return where the predicted pose puts it, a line to the
landmark it was paired with, the gates of the landmarks it was judged against, the metrics that
score it against the truth, and the words that say why.

Entities (under the recorder's prefix): ``world/association/returns`` (points, coloured by verdict
or decision), ``world/association/pairs`` (return to landmark), ``world/association/gates`` (the
set of landmark positions whose predicted return is inside the gate: the ellipse D^2 = chi2_2(gate)
of C_j = H_j P H_j^T + Q mapped into the world through H_landmark^-1); ``metrics/association/``
``per_scan/{correct,wrong,spurious,missed}``, ``so_far/{precision,recall}`` (with truth),
``map/{landmarks,true_landmarks_seen}`` and ``jcbb_nodes``; with truth also
``world/association/mistakes``, each wrong or clutter pairing crossed, which History keeps. And
``world/scan``: a frame at the predicted pose (translated there, y flipped as the world is), the
origin of the Scan view, which follows the robot with it.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from slamviz.core.association.decisions import Association, Tally
from slamviz.core.models import Models
from slamviz.core.numerics import Matrix, ellipse_points
from slamviz.core.steps import State
from slamviz.sinks.rerun import style

GREY = (150, 150, 150)
#: Colours by verdict against the truth, and by decision where the truth is not known: a palette of
#: the association's own (none is a course colour: magenta, blue, red, green, gold, white), the
#: mistakes the hot ones, and marked with a cross as well.
COLORS = {
    "correct": (60, 200, 200),  # turquoise
    "wrong": (255, 0, 110),  # crimson
    "spurious": (200, 120, 255),  # lilac: clutter paired with a landmark
    "missed": style.HEADING,  # orange (the association's alone)
    "duplicate": style.HEADING,
    "new": (255, 180, 220),  # pale pink
    "clutter-new": (200, 120, 255),
    "discarded": GREY,
    "clutter-discarded": GREY,
    "paired": (60, 200, 200),
}
GATE = (200, 200, 120, 150)
METRICS = ("correct", "wrong", "spurious", "missed")
MISTAKES = ("wrong", "spurious")
NOW = ("returns", "pairs", "gates")  # the entities shown at their own update only


def gate_ellipses(association: Association) -> Matrix:
    """Each gate's closed outline (g, samples + 1, 2) in the world."""
    if not len(association.gate_ids):
        return np.zeros((0, 2, 2))
    return ellipse_points(association.gate_centres, association.gate_covariances, np.sqrt(association.gate_threshold))


def mistake_crosses(lines: Matrix) -> Matrix:
    """A cross (two strokes, (2k, 2, 2)) at the middle of each of the k lines (k, 2, 2), each
    stroke a fifth of its line's length: a wrong pairing marked by its shape as well as its colour."""
    middle = lines.mean(axis=1)[:, None]  # (k, 1, 2)
    half = 0.1 * np.maximum(np.linalg.norm(lines[:, 1] - lines[:, 0], axis=1), 1e-3)  # (k,)
    offsets = half[:, None, None] * (np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2))[None]  # (k, 2 strokes, 2)
    return np.stack([middle - offsets, middle + offsets], axis=2).reshape(-1, 2, 2)


def log_association(recorder, association: Association, pose: np.ndarray, state: State, models: Models) -> None:
    """The scan's returns seen from the predicted ``pose``, their pairs and the gates (``recorder``:
    the ``Recorder`` whose step is being logged)."""
    points = models.points(pose, association.scan)
    colors = [COLORS[r.verdict or r.decision] if r.decision != "discarded" or r.verdict else GREY for r in association.returns]
    quiet = ("correct", "paired", "new")  # labelled only where something is worth reading about
    labels = ["" if (r.verdict or r.decision) in quiet else f"r{r.index} {r.verdict or r.decision}" for r in association.returns]
    recorder.gather(
        "world/association/returns", rr.Points2D, positions=points, colors=colors, labels=labels, radii=[style.POINT]
    )
    ids = set(state.landmark_ids)
    paired = [r for r in association.returns if r.decision == "paired" and r.landmark in ids]
    pairs = [(points[r.index], state.landmark_means()[(state.slot(r.landmark) - 3) // 2], COLORS[r.verdict or "paired"])
             for r in paired]
    strips = np.array([[a, b] for a, b, _ in pairs]).reshape(-1, 2, 2)
    wrong = np.array([r.verdict in MISTAKES for r in paired], dtype=bool)
    crosses = mistake_crosses(strips[wrong])
    colors = [c for _, _, c in pairs] + [COLORS["wrong"]] * len(crosses)
    recorder.gather(
        "world/association/pairs", rr.LineStrips2D, strips=np.concatenate([strips, crosses]), colors=colors or [GREY],
        radii=[style.LINE],
    )
    if association.labelled:  # every wrong pairing stays in History, crossed: where the map was damaged
        recorder.gather(
            "world/association/mistakes", rr.LineStrips2D, strips=np.concatenate([strips[wrong], crosses]),
            colors=[COLORS["wrong"]], radii=[style.LINE],
        )
    recorder.gather("world/scan", rr.Transform3D, translation=[[pose[0], pose[1], 0.0]], scale=[[1.0, -1.0, 1.0]])
    recorder.gather(
        "world/association/gates", rr.LineStrips2D, strips=gate_ellipses(association), colors=[GATE], radii=[style.THIN]
    )


def log_association_metrics(recorder, association: Association, tally: Tally) -> None:
    """Per scan: each verdict's count and JCBB's nodes; so far: precision, recall, the map's
    confirmed landmarks and the true landmarks seen."""
    counts = association.counts()
    if association.labelled:
        for name in METRICS:
            recorder.scalar(f"metrics/association/per_scan/{name}", counts[name])
        for name, value in (("precision", tally.precision), ("recall", tally.recall)):
            if not math.isnan(value):
                recorder.scalar(f"metrics/association/so_far/{name}", value)
        recorder.scalar("metrics/association/map/true_landmarks_seen", len(tally.seen))
    recorder.scalar("metrics/association/map/landmarks", tally.map_landmarks)
    recorder.scalar("metrics/association/jcbb_nodes", association.nodes)


def narrate_association(association: Association) -> str:
    """Per return: its distances to the nearest candidates, the decision and why."""
    gate = association.gate_threshold
    new = association.new_landmark_threshold
    lines = [(
        f"**Association ({association.method})**: pair if D^2 < {gate:.2f} (chi2_2 at {association.gate:g}); "
        f"start a landmark if D^2 > {new:.2f} to every landmark (at {association.new_landmark_gate:g})."
    )]
    if association.budget_spent:
        lines.append(
            f"JCBB ran out of its node budget ({association.nodes} nodes visited): this scan fell back to nearest neighbour."
        )
    elif association.method == "jcbb" and association.nodes:
        lines.append(
            f"JCBB visited {association.nodes} nodes; the pairing's joint D^2 = {association.joint_d2:.2f}."
        )
    for r in association.returns:
        near = ", ".join(f"L{j} {d2:.2f}" for j, d2 in r.candidates) or "none within the new-landmark gate"
        if r.decision == "paired":
            why = f"paired with L{r.landmark}"
            nearest = r.candidates[0][0] if r.candidates else None
            if nearest is not None and nearest != r.landmark:
                why += " (not the nearest: the joint test or an earlier return chose otherwise)"
            if r.tentative:
                why += ", a tentative landmark: started again from this return, nothing else corrected"
        elif r.decision == "new":
            why = f"new landmark L{r.landmark}: beyond the new-landmark gate of every landmark"
        else:
            why = "discarded: outside every gate it could pair in, but too near a landmark to start one"
        verdict = f" [{r.verdict}]" if r.verdict else ""
        lines.append(f"- r{r.index}: D^2 {near} -> {why}{verdict}")
    if association.confirmed:
        lines.append("Confirmed: " + ", ".join(f"L{j}" for j in association.confirmed) + ".")
    if association.dropped:
        lines.append(
            "Dropped (tentative, not paired again; marginalised out): " + ", ".join(f"L{j}" for j in association.dropped) + "."
        )
    return "\n".join(lines)
