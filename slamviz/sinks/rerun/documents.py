"""The recording's words: its description, the evaluation table and one log line per step."""

from __future__ import annotations

import re

import numpy as np

from slamviz.core.evaluation import LandmarkErrors
from slamviz.core.filters import FilterConfig
from slamviz.core.models import family_of
from slamviz.core.records import Dataset
from slamviz.core.steps import InitStep, PredictStep, Step
from slamviz.sinks.console import distance
from slamviz.sinks.rerun.narration import describe_control


def description(dataset: Dataset, config: FilterConfig, ellipse_sigma: float) -> str:
    """What the recording shows, with links that select the entities in the viewer."""
    if family_of(dataset).noise_from_records:
        sigmas = "relative-pose odometry and robot-frame points, each with the noise its line gives"
    else:
        sigmas = ", ".join(f"{name} = {value:g}" for name, value in config.sigmas.as_dict().items())
    n = f"{ellipse_sigma:g}"
    return f"""# EKF-SLAM on `{dataset.path}`

{dataset.k} landmarks, {len(dataset.records)} records after the first line. Update mode
**{config.update}**, initial cross-covariance **{config.init_cross_cov}**, Jacobians **{config.jacobians}**; {sigmas}.

Scrub the **step** timeline: step 0 initialises the landmarks from the first measurement line,
then every record is one step: a *predict* (a control) or an *update* (a measurement line).
The **t** timeline counts poses as the course does (+1 after each update).

| colour | what |
|---|---|
| magenta | [pose ellipse after predict](recording://world/robot/covariance/predicted) |
| blue | [pose ellipse after update](recording://world/robot/covariance/updated) |
| red | [landmark ellipse at initialisation](recording://world/landmarks/covariance/current) |
| green | landmark ellipse after an update |
| gold | [ground-truth landmarks](recording://world/landmarks/truth) (when given) |
| cyan rays | [measurements](recording://world/measurements), drawn from the predicted pose (the centre of the magenta ellipse): the gap between a ray's end and its landmark is the innovation |

Ellipses are {n}-sigma contours of the 2x2 position covariance. **History** shows every past
ellipse at once, like the course figure (on a long run, pose and landmark ellipses at a cadence that
keeps them apart); **Current step** shows only the present state.
[P](recording://covariance/P) is the full covariance (colour scale +-max|P| at each step),
[correlation](recording://covariance/correlation) the same normalised to [-1, 1]: watch
predict spread correlation along the pose rows and updates weave landmarks together.
"""


def update_mode(text: str) -> str | None:
    """The update mode a ``description`` states ("sequential", "batch"), None in another text."""
    found = re.search(r"Update mode\s+\*\*(\w+)\*\*", text)
    return None if found is None else found.group(1)


def evaluation(errors: LandmarkErrors) -> str:
    """The per-landmark Euclidean / Mahalanobis table in markdown."""
    rows = [
        "# Evaluation",
        "",
        "Final landmark estimates against ground truth: Euclidean distance |e| and Mahalanobis "
        "distance sqrt(e^T P_jj^-1 e), e = estimate - truth.",
        "",
        "| landmark | estimate | truth | Euclidean | Mahalanobis |",
        "|---|---|---|---:|---:|",
    ]
    for j, est, true, e, m in zip(
        errors.ids, errors.estimates, errors.truth, errors.euclidean, errors.mahalanobis
    ):
        rows.append(
            f"| L{j} | ({est[0]:.4f}, {est[1]:.4f}) | ({true[0]:.4f}, {true[1]:.4f}) | {e:.4f} | {distance(m)} |"
        )
    rows.append(f"| **mean** | | | **{errors.mean_euclidean:.4f}** | **{distance(errors.mean_mahalanobis)}** |")
    if errors.undefined:
        rows += ["", f"n/a: {errors.undefined} landmarks' P_jj are not positive definite, so no Mahalanobis "
                 "distance exists for them; the mean is over the others."]
    return "\n".join(rows) + "\n"


def log_line(index: int, step: Step) -> str:
    """One line: the step, its kind, its source line and its numbers."""
    head = f"step {index} {step.kind} (line {step.record.line}):"
    if isinstance(step, InitStep):
        listed = ", ".join(f"L{j}" for j in step.landmarks) or "no landmarks"
        return f"{head} initialised {listed} from {_pose(step.pose.mean)}"
    sigma_before = np.sqrt(np.diagonal(step.prior.cov))
    sigma_after = np.sqrt(np.diagonal(step.posterior.cov))
    change = f"pose {_pose(step.posterior.mean)}, sigma {_triple(sigma_before)} -> {_triple(sigma_after)}"
    if isinstance(step, PredictStep):
        return f"{head} {describe_control(step.record)}; {change}"
    return f"{head} {len(step.innovations)} landmarks, NIS {step.nis:.3f} ({step.dof} dof); {change}"


def _pose(p: np.ndarray) -> str:
    return f"(x {p[0]:.4f}, y {p[1]:.4f}, theta {p[2]:.4f})"


def _triple(v: np.ndarray) -> str:
    return f"({v[0]:.4f}, {v[1]:.4f}, {v[2]:.4f})"
