"""predict: the pose, G inferred from the pose-map covariance, the rotated motion noise (docs/model.md "Motion")."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from slamviz.core.models.course import motion, rotation
from slamviz.core.numerics import Matrix, jacobian
from slamviz.teaching.check import probes
from slamviz.teaching.check.findings import Finding, call, finding
from slamviz.teaching.check.beyond import notes_beyond
from slamviz.teaching.student import StudentFilter

PREDICT_POSE = np.array([1.0, 2.0, 0.6])
CONTROL = (1.5, 0.4)
G_TEXT = "G = [[1, 0, -d sin(theta)], [0, 1, d cos(theta)], [0, 0, 1]], theta before the move"

FUNCTION = "predict"
#: The checks in the course's setting, in order (a grade's tests).
CHECKS = (
    "mean",
    "motion Jacobian G",
    "motion noise",
    "pose covariance",
    "landmark block",
    "symmetric",
    "positive semi-definite",
)


def checks(student: StudentFilter, setting: probes.Setting) -> Iterator[Finding]:
    k, (d, alpha) = setting.k, CONTROL
    x = probes.state_of(PREDICT_POSE, k)
    n = len(x)
    names = probes.names_of(k)
    shapes = ((n, 1), (n, n))
    P = probes.covariance(n)
    quiet = P.copy()
    quiet[:3, :] = quiet[:, :3] = 0.0

    def predict(case: str, P_in: Matrix) -> tuple:
        return call(
            student, "predict", case, probes.column(x), P_in, probes.column([d, alpha]), setting.R, k, shapes=shapes
        )

    X_pre, P_pre = predict(f"k = {k}, d = {d}, alpha = {alpha}, a full P", P)
    _, P_noise = predict("the same with P's pose rows and columns zero", quiet)

    expected = np.concatenate([motion(x[:3], d, alpha), x[3:]])
    wrong = np.flatnonzero(np.abs(probes.state_difference(X_pre[:, 0], expected)) > 1e-9)
    problems = [f"X_pre[{i}] ({names[i]}) is {X_pre[i, 0]:+.4f}, expected {expected[i]:+.4f}" for i in wrong]
    yield finding(
        "predict",
        "mean",
        problems,
        "X_pre moves the pose by x += d cos(theta), y += d sin(theta), theta += alpha and keeps the landmarks",
        "predict moves the pose only, never a landmark"
        if (wrong >= 3).any()
        else "x' = x + d cos(theta), y' = y + d sin(theta), theta' = theta + alpha, with theta before the move (docs/model.md \"Motion\")",
    )

    G = P_pre[:3, 3:] @ np.linalg.pinv(P[:3, 3:])
    G_fd = jacobian(lambda p: motion(p, d, alpha), x[:3])
    if np.allclose(G, np.eye(3), atol=1e-9) and not np.allclose(G_fd, np.eye(3), atol=1e-9):
        problems = ["P_pre[pose, map] is P[pose, map] unchanged: the pose-landmark block must become G P[pose, map]"]
    else:
        pose_names = ("x", "y", "theta")
        problems = probes.entry_problems(
            "G", G, G_fd, lambda i, j: f"d({pose_names[i]}')/d({pose_names[j]})", 1e-6, 1e-6
        )
    yield finding(
        "predict",
        "motion Jacobian G",
        problems,
        "motion Jacobian G (inferred from P_pre[pose, map] = G P[pose, map]) matches finite differences",
        f'{G_TEXT}; P_pre[pose, map] = G P[pose, map] (docs/model.md "Motion")',
    )

    yield _noise_finding(P_noise[:3, :3], x[2], alpha, names, setting)

    candidates = [J @ P[:3, :3] @ J.T + P_noise[:3, :3] for J in (G, G_fd)]  # your G, or the model's
    problems = min(
        (
            probes.entry_problems("P_pre", P_pre[:3, :3], own, probes.cov_names(names), 1e-9 * np.abs(own).max(), 1e-8)
            for own in candidates
        ),
        key=len,
    )
    yield finding(
        "predict",
        "pose covariance",
        problems,
        "P_pre[pose, pose] = G P[pose, pose] G^T + motion noise (with your noise)",
        'P_pre[pose, pose] = G P[pose, pose] G^T + R_world: G on both sides (docs/model.md "Motion")',
    )

    unchanged = P_pre.copy()
    unchanged[3:, 3:] = P[3:, 3:]
    problems = probes.entry_problems("P_pre", P_pre, unchanged, probes.cov_names(names), 1e-12 * np.abs(P).max(), 1e-12)
    yield finding(
        "predict",
        "landmark block",
        problems,
        "P_pre[map, map] is P[map, map] unchanged",
        "predict changes only the 3 pose rows and columns of P; the landmark block stays as it is",
    )
    yield from probes.covariance_findings(
        "predict",
        "P_pre",
        P_pre,
        names,
        "P_pre = its transpose: with P_pre[:3, 3:] = G P[:3, 3:] also set P_pre[3:, :3] to its transpose",
    )


notes = notes_beyond(checks)


def _noise_finding(noise: Matrix, theta: float, alpha: float, names: list[str], setting: probes.Setting) -> Finding:
    """With P's pose rows and columns zero, P_pre[pose, pose] = Rot(theta) R Rot(theta)^T (docs/model.md "Motion")."""
    expected = rotation(theta) @ setting.R @ rotation(theta).T
    tol = 1e-9 * np.abs(expected).max()

    def near(M: Matrix) -> bool:
        return bool(np.abs(noise - M).max() <= tol)

    if near(expected):
        problems = []
    elif setting.correlated and near(rotation(theta) @ np.diag(np.diag(setting.R)) @ rotation(theta).T):
        problems = ["uses only the diagonal of control_cov"]
    elif near(setting.R):
        problems = ["P_pre[pose, pose] is control_cov as given: the motion noise is not rotated into the world frame"]
    elif near(rotation(theta + alpha) @ setting.R @ rotation(theta + alpha).T):
        problems = ["the motion noise is rotated with the heading after the move (theta + alpha), not before it"]
    elif near(rotation(theta).T @ setting.R @ rotation(theta)):
        problems = [
            "the motion noise is rotated the wrong way: Rot(theta)^T R Rot(theta) instead of Rot(theta) R Rot(theta)^T"
        ]
    else:
        problems = probes.entry_problems("P_pre", noise, expected, probes.cov_names(names), tol, 1e-9)
    return finding(
        "predict",
        "motion noise",
        problems,
        "motion noise is R rotated into the world frame, Rot(theta) R Rot(theta)^T",
        "R_world = Rot(theta) R Rot(theta)^T, Rot(theta) = [[c, -s, 0], [s, c, 0], [0, 0, 1]], "
        'theta before the move, added to the pose block only (docs/model.md "Motion")',
    )
