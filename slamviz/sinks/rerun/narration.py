"""Plain-language narration of each step, with the actual numbers, for a student to follow."""

from __future__ import annotations

import numpy as np

from slamviz.core.filters.jacobians import Jacobians
from slamviz.core.filters.protocol import Linearises, capability
from slamviz.core.models import MeasurementModel, Models
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.records import Control, Motion
from slamviz.core.stats import band
from slamviz.core.steps import InitStep, Innovation, PoseBelief, PredictStep, Step, UpdateStep
from slamviz.sinks.rerun.heatmap import correlation

STRONG = 0.5  # |correlation| from which a correlation is called strong
MAX_LISTED = 6


def describe_control(control: Motion) -> str:
    """A control in words: the course's (d, alpha), or a relative pose."""
    if isinstance(control, Control):
        return f"drive {control.d:.3f} m, then turn {np.degrees(control.alpha):+.1f} deg"
    dx, dy, dtheta = control.delta
    return f"move ({dx:.3f}, {dy:.3f}) m in the robot frame and turn {np.degrees(dtheta):+.2f} deg"


def describe_innovation(nu: Vector, model: MeasurementModel) -> str:
    """One observation's innovation (2,) in words, by the model's components: angles in degrees,
    the rest in metres, and the frame they are in."""
    parts = [
        f"{name} {np.degrees(v):+.2f} deg" if angle else f"{name} {v:+.3f} m"
        for (name, angle), v in zip(model.components, nu)
    ]
    return ", ".join(parts) + (f" ({model.frame})" if model.frame else "")


def jacobians_of(state: object) -> Jacobians | None:
    """The linearisation points of the filter ``state`` (``filters.jacobians``), if it chooses them."""
    found = capability(state, Linearises)
    return None if found is None else found.jacobians


def narrate(index: int, step: Step, models: Models, new_correlations: list[str], jacobians: Jacobians | None = None) -> str:
    """Markdown for step ``index``: what the filter just did and what it changed, in the words
    of its ``models``; where each correction's H was evaluated when ``jacobians`` says."""
    head = f"### Step {index}: {step.kind} (line {step.record.line})\n\n"
    if isinstance(step, InitStep):
        return head + _initialised(step.landmarks, step.pose) + "\n"
    if isinstance(step, PredictStep):
        return head + _predict(step, models) + "\n"
    joint = len({id(inn.posterior) for inn in step.innovations}) == 1 and len(step.innovations) > 1
    before = step.prior
    items = []
    for inn in step.innovations:
        items.append("- " + narrate_correction(inn, models, None if joint else before, jacobians))
        before = inn.posterior
    body = [_update_intro(step), "\n".join(items)] if items else [_update_intro(step)]
    if joint:
        body.append(
            f"All at once (batch): pose sigma {_sigmas(step.prior.cov)} -> {_sigmas(step.posterior.cov)}."
        )
    if step.initialised:
        body.append(_initialised(step.initialised, step.posterior))
    if new_correlations:
        body.append(
            f"New strong correlations (|rho| >= {STRONG}): " + ", ".join(new_correlations[:MAX_LISTED])
            + (f" and {len(new_correlations) - MAX_LISTED} more." if len(new_correlations) > MAX_LISTED else ".")
            + " Every update ties the landmarks it sees to the pose and, through it, to each other."
        )
    return head + "\n\n".join(body) + "\n"  # paragraphs, the landmarks as one list


def narrate_correction(inn: Innovation, models: Models, before: PoseBelief | None, jacobians: Jacobians | None = None) -> str:
    """One landmark's correction: its innovation, NIS, and the sigmas it shrank (the pose's
    only when ``before`` is given: in batch mode the landmarks share one correction), and where
    its H was evaluated when ``jacobians`` is not the plain EKF's."""
    dof = len(models.measurement.components)
    lo, hi = band(dof)
    verdict = "inside" if lo <= inn.nis <= hi else "OUTSIDE"
    parts = [
        f"**L{inn.landmark}**: innovation {describe_innovation(inn.nu, models.measurement)}; "
        f"NIS {inn.nis:.2f}, {verdict} its 95% band [{lo:.2f}, {hi:.2f}] for {dof} dof"
    ]
    if before is not None:
        parts.append(f"pose sigma {_sigmas(before.cov)} -> {_sigmas(inn.posterior.cov)}")
    parts.append(f"L{inn.landmark} sigma (x, y) {_pair(inn.landmark_cov_prior)} -> {_pair(inn.landmark_cov)} m")
    if jacobians is not None and (where := jacobians.describe(inn.landmark)):
        parts.append(where)
    return "; ".join(parts) + "."


def correlations_created(before: Matrix | None, after: Matrix, names: list[str], involving: set[int]) -> list[str]:
    """Pairs of state entries whose |correlation| became strong between ``before`` and ``after``,
    among rows ``involving`` (the pose and the observed landmarks), strongest first."""
    if before is None or before.shape != after.shape:
        return []
    rho_before, rho_after = correlation(before), correlation(after)
    rows = sorted(involving)
    found = []
    for i in rows:
        for j in range(len(after)):
            if j <= i and j in involving:
                continue
            if _same_block(i, j):
                continue
            if abs(rho_after[i, j]) >= STRONG > abs(rho_before[i, j]):
                found.append((abs(rho_after[i, j]), f"{names[i]}-{names[j]} {rho_after[i, j]:+.2f}"))
    return [text for _, text in sorted(found, reverse=True)]


def _predict(step: PredictStep, models: Models) -> str:
    before, after = step.prior.mean, step.posterior.mean
    moved = float(np.hypot(*(after[:2] - before[:2])))
    return (
        f"The control says: {describe_control(step.record)}. "
        f"The pose moved {moved:.3f} m, from ({before[0]:.3f}, {before[1]:.3f}) to ({after[0]:.3f}, {after[1]:.3f}), "
        f"heading {np.degrees(before[2]):.1f} -> {np.degrees(after[2]):.1f} deg. Nothing was measured, so "
        f"uncertainty only grows: pose sigma {_sigmas(step.prior.cov)} -> {_sigmas(step.posterior.cov)}. "
        "The landmarks' own uncertainty is untouched; their correlation with the pose is carried along."
    )


def _update_intro(step: UpdateStep) -> str:
    n = len(step.innovations)
    if not n and step.record.landmark_ids and not step.initialised:
        return (
            f"The measurement saw {len(step.record.landmark_ids)} landmarks; this filter reports no "
            f"innovations, only its result: pose sigma {_sigmas(step.prior.cov)} -> {_sigmas(step.posterior.cov)}."
        )
    if not n:
        return "The robot saw no landmark it already knew."
    lo, hi = band(step.dof)
    return (
        f"The robot measured {n} known landmark{'s' if n > 1 else ''}; NIS of the line {step.nis:.2f} "
        f"(95% band [{lo:.2f}, {hi:.2f}] for {step.dof} dof). Landmark by landmark, in the order used:"
    )


def _initialised(ids: tuple[int, ...], pose: PoseBelief) -> str:
    if not ids:
        return "The first pose saw no landmark: the map starts empty and grows with the first sightings."
    listed = ", ".join(f"L{j}" for j in ids)
    return (
        f"Landmarks seen for the first time ({listed}) were placed where the measurement says, seen "
        f"from the pose ({pose.mean[0]:.3f}, {pose.mean[1]:.3f}, {np.degrees(pose.mean[2]):.1f} deg); "
        "their uncertainty combines the pose's and the sensor's (red ellipses)."
    )


def _sigmas(cov: Matrix) -> str:
    s = np.sqrt(np.diagonal(cov))
    return f"(x {s[0]:.3f} m, y {s[1]:.3f} m, theta {np.degrees(s[2]):.2f} deg)"


def _pair(cov: Matrix) -> str:
    s = np.sqrt(np.diagonal(cov))
    return f"({s[0]:.4f}, {s[1]:.4f})"


def _same_block(i: int, j: int) -> bool:
    """Entries of the pose, or of one landmark, are not 'new correlations' between things."""
    if i < 3 and j < 3:
        return True
    return i >= 3 and j >= 3 and (i - 3) // 2 == (j - 3) // 2
