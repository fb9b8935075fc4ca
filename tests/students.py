"""Test students, written for slamviz's tests (none copied from anywhere): a correct filter in the
course's shapes, and variants with one habit (correct in the course's setting) or one bug each."""

from __future__ import annotations

# A correct filter in the course's shapes, dense matrices, one batch update.
CORRECT = """
import numpy as np


def warp2pi(angle_rad):
    return (angle_rad + np.pi) % (2 * np.pi) - np.pi


def init_landmarks(init_measure, init_measure_cov, init_pose, init_pose_cov):
    k = init_measure.shape[0] // 2
    x, y, theta = init_pose[:, 0]
    landmark = np.zeros((2 * k, 1))
    landmark_cov = np.zeros((2 * k, 2 * k))
    for i in range(k):
        beta, r = init_measure[2 * i, 0], init_measure[2 * i + 1, 0]
        c, s = np.cos(theta + beta), np.sin(theta + beta)
        landmark[2 * i:2 * i + 2, 0] = [x + r * c, y + r * s]
        L_p = np.array([[1.0, 0.0, -r * s], [0.0, 1.0, r * c]])
        L_z = np.array([[-r * s, c], [r * c, s]])
        landmark_cov[2 * i:2 * i + 2, 2 * i:2 * i + 2] = (
            L_p @ init_pose_cov @ L_p.T + L_z @ init_measure_cov @ L_z.T)
    return k, landmark, landmark_cov


def predict(X, P, control, control_cov, k):
    n = 3 + 2 * k
    d, alpha = control[0, 0], control[1, 0]
    theta = X[2, 0]
    c, s = np.cos(theta), np.sin(theta)
    X_pre = X.copy()
    X_pre[0:3, 0] = [X[0, 0] + d * c, X[1, 0] + d * s, warp2pi(theta + alpha)]
    G = np.eye(n)
    G[0, 2], G[1, 2] = -d * s, d * c
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_world = rot @ control_cov @ rot.T
    F = np.hstack([np.eye(3), np.zeros((3, 2 * k))])
    P_pre = G @ P @ G.T + F.T @ R_world @ F
    return X_pre, P_pre


def update(X_pre, P_pre, measure, measure_cov, k):
    n = 3 + 2 * k
    x, y, theta = X_pre[0:3, 0]
    H = np.zeros((2 * k, n))
    z_hat = np.zeros((2 * k, 1))
    for i in range(k):
        dx, dy = X_pre[3 + 2 * i, 0] - x, X_pre[4 + 2 * i, 0] - y
        q = dx ** 2 + dy ** 2
        sq = np.sqrt(q)
        z_hat[2 * i:2 * i + 2, 0] = [warp2pi(np.arctan2(dy, dx) - theta), sq]
        H[2 * i:2 * i + 2, 0:3] = [[dy / q, -dx / q, -1.0], [-dx / sq, -dy / sq, 0.0]]
        H[2 * i:2 * i + 2, 3 + 2 * i:5 + 2 * i] = [[-dy / q, dx / q], [dx / sq, dy / sq]]
    nu = measure - z_hat
    nu[0::2] = warp2pi(nu[0::2])
    S = H @ P_pre @ H.T + np.kron(np.eye(k), measure_cov)
    K = P_pre @ H.T @ np.linalg.inv(S)
    X = X_pre + K @ nu
    P = (np.eye(n) - K @ H) @ P_pre
    return X, P
"""

# The same update landmark by landmark, re-linearising after each: correct too.
SEQUENTIAL_UPDATE = """
def update(X_pre, P_pre, measure, measure_cov, k):
    n = 3 + 2 * k
    X, P = X_pre.copy(), P_pre.copy()
    for i in range(k):
        dx, dy = X[3 + 2 * i, 0] - X[0, 0], X[4 + 2 * i, 0] - X[1, 0]
        q = dx ** 2 + dy ** 2
        sq = np.sqrt(q)
        H = np.zeros((2, n))
        H[:, 0:3] = [[dy / q, -dx / q, -1.0], [-dx / sq, -dy / sq, 0.0]]
        H[:, 3 + 2 * i:5 + 2 * i] = [[-dy / q, dx / q], [dx / sq, dy / sq]]
        nu = measure[2 * i:2 * i + 2] - np.array([[np.arctan2(dy, dx) - X[2, 0]], [sq]])
        nu[0] = warp2pi(nu[0])
        S = H @ P @ H.T + measure_cov
        K = P @ H.T @ np.linalg.inv(S)
        X = X + K @ nu
        P = P - K @ S @ K.T
    return X, P


def measure_at(X, i):
    dx, dy = X[3 + 2 * i, 0] - X[0, 0], X[4 + 2 * i, 0] - X[1, 0]
    return np.array([[np.arctan2(dy, dx) - X[2, 0]], [np.hypot(dx, dy)]])
"""
SEQUENTIAL = CORRECT[: CORRECT.index("def update(")] + SEQUENTIAL_UPDATE

# (name, snippet of CORRECT, its replacement): each a single typical bug.
BUGS = {
    "bearing_theta_sign": ("[[dy / q, -dx / q, -1.0], [-dx / sq", "[[dy / q, -dx / q, 1.0], [-dx / sq"),
    "noise_not_rotated": ("R_world = rot @ control_cov @ rot.T", "R_world = control_cov"),
    "predict_wrong_shape": ("    return X_pre, P_pre", "    return X_pre, P_pre[:, :-1]"),
    "update_raises": ("K = P_pre @ H.T @ np.linalg.inv(S)", "K = P_pre @ H.T @ np.linalg.inv(S[:, :-1])"),
    "asymmetric_predict": (
        "    P_pre = G @ P @ G.T + F.T @ R_world @ F\n",
        "    P_pre = P.copy()\n"
        "    P_pre[:3, :3] = G[:3, :3] @ P[:3, :3] @ G[:3, :3].T + R_world\n"
        "    P_pre[:3, 3:] = G[:3, :3] @ P[:3, 3:]\n",
    ),
    "stale_sequential_innovation": (  # in SEQUENTIAL_UPDATE: innovations all taken at X_pre
        "nu = measure[2 * i:2 * i + 2] - np.array([[np.arctan2(dy, dx) - X[2, 0]], [sq]])",
        "nu = measure[2 * i:2 * i + 2] - measure_at(X_pre, i)",
    ),
    "motion_jacobian_sign": ("G[0, 2], G[1, 2] = -d * s, d * c", "G[0, 2], G[1, 2] = d * s, d * c"),
    "sensor_jacobian_columns": (
        "L_z = np.array([[-r * s, c], [r * c, s]])",
        "L_z = np.array([[c, -r * s], [s, r * c]])",
    ),
    "scalar_only_warp": (
        "    return (angle_rad + np.pi) % (2 * np.pi) - np.pi\n",
        "    while angle_rad > np.pi:\n        angle_rad -= 2 * np.pi\n"
        "    while angle_rad < -np.pi:\n        angle_rad += 2 * np.pi\n    return angle_rad\n",
    ),
}


# Habits seen in real submissions, each correct for the course's own calls: they must pass, with a note.
HABITS = {
    "hardcoded_k6": (  # the course's data has six landmarks
        "    k = init_measure.shape[0] // 2\n",
        "    k = 6\n    rays = init_measure.reshape((6, 2))\n",
    ),
    "diagonal_combination": (  # exact for the course's diagonal noise
        "        landmark_cov[2 * i:2 * i + 2, 2 * i:2 * i + 2] = (\n"
        "            L_p @ init_pose_cov @ L_p.T + L_z @ init_measure_cov @ L_z.T)",
        "        J = np.hstack((L_p, L_z))\n"
        "        C = np.diag(np.hstack((init_pose_cov.diagonal(), init_measure_cov.diagonal())))\n"
        "        landmark_cov[2 * i:2 * i + 2, 2 * i:2 * i + 2] = J @ C @ J.T",
    ),
    "one_angle_warp": (  # warp2pi on floats only, and the update wraps one bearing at a time
        "    return (angle_rad + np.pi) % (2 * np.pi) - np.pi\n",
        "    while angle_rad > np.pi:\n        angle_rad -= 2 * np.pi\n"
        "    while angle_rad < -np.pi:\n        angle_rad += 2 * np.pi\n    return angle_rad\n",
    ),
    "unwrapped_theta": ("warp2pi(theta + alpha)]", "theta + alpha]"),  # the course wraps bearings only
    # The write-up wraps beta_hat, not the innovation: exact while no measured bearing nears +-pi.
    "unwrapped_innovation": ("    nu[0::2] = warp2pi(nu[0::2])\n", ""),
    "prints": (
        "    n = 3 + 2 * k\n    x, y, theta",
        "    n = 3 + 2 * k\n    print('update with', k, 'landmarks')\n    x, y, theta",
    ),
}
HABIT_FIXES = {
    "one_angle_warp": (
        "    nu[0::2] = warp2pi(nu[0::2])\n",
        "    for i in range(k):\n        nu[2 * i, 0] = warp2pi(nu[2 * i, 0])\n",
    ),
}

BUGS.update(
    {
        "h_at_measurement": (  # H from the landmark the measurement gives; z_hat from the estimate
            "        q = dx ** 2 + dy ** 2\n        sq = np.sqrt(q)\n        z_hat[2 * i:2 * i + 2, 0] = [warp2pi(np.arctan2(dy, dx) - theta), sq]\n",
            "        z_hat[2 * i:2 * i + 2, 0] = [warp2pi(np.arctan2(dy, dx) - theta), np.hypot(dx, dy)]\n"
            "        b, r = measure[2 * i, 0], measure[2 * i + 1, 0]\n"
            "        dx, dy = r * np.cos(theta + b), r * np.sin(theta + b)\n"
            "        q = dx ** 2 + dy ** 2\n        sq = np.sqrt(q)\n",
        ),
        "z_hat_plus_variances": (
            "z_hat[2 * i:2 * i + 2, 0] = [warp2pi(np.arctan2(dy, dx) - theta), sq]",
            "z_hat[2 * i:2 * i + 2, 0] = np.array([warp2pi(np.arctan2(dy, dx) - theta), sq]) + np.diag(measure_cov)",
        ),
        "numpy1_scalar": ("    theta = X[2, 0]\n", "    theta = float(X[2])\n"),  # fine in numpy 1, an error in numpy 2
        "z_hat_from_measurement": (  # the innovation is then always zero
            "z_hat[2 * i:2 * i + 2, 0] = [warp2pi(np.arctan2(dy, dx) - theta), sq]",
            "z_hat[2 * i:2 * i + 2, 0] = measure[2 * i:2 * i + 2, 0]",
        ),
        "unwrapped_bearing": (  # neither beta_hat nor the innovation wrapped: 2 pi off once the heading nears pi
            "    nu = measure - z_hat\n    nu[0::2] = warp2pi(nu[0::2])\n",
            "    nu = measure - z_hat\n",
        ),
    }
)
BLOCK = "            L_p @ init_pose_cov @ L_p.T + L_z @ init_measure_cov @ L_z.T)"
BUGS.update(
    {
        "landmark_cov_without_pose": (BLOCK, "            L_z @ init_measure_cov @ L_z.T)"),  # L_p never formed
        "constant_landmark_cov": (BLOCK, "            np.eye(2))"),  # neither Jacobian formed
        "landmark_cov_plus_constant": (BLOCK, BLOCK[:-1] + " + 0.01 * np.eye(2))"),
    }
)
BUG_FIXES = {
    "unwrapped_bearing": (
        "[warp2pi(np.arctan2(dy, dx) - theta), sq]",
        "[np.arctan2(dy, dx) - theta, sq]",
    ),
}


def student_file(tmp_path, bug: str | None = None, source: str = CORRECT):
    """The student ``source`` with ``BUGS[bug]`` (or ``HABITS[bug]``) applied, written to tmp_path."""
    if bug is not None:
        source = _applied(source, bug)
    path = tmp_path / f"student_{bug or 'ok'}.py"
    path.write_text(source)
    return path


# What each bug must be reported as first: (function, check), from what the bug is.
CAUSES = {
    "bearing_theta_sign": ("update", "measurement Jacobian H"),
    "noise_not_rotated": ("predict", "motion noise"),
    "predict_wrong_shape": ("predict", "call"),
    "update_raises": ("update", "call"),
    "asymmetric_predict": ("predict", "symmetric"),
    "stale_sequential_innovation": ("update", "Kalman gain"),
    "motion_jacobian_sign": ("predict", "motion Jacobian G"),
    "sensor_jacobian_columns": ("init_landmarks", "Jacobian L_z"),
    "scalar_only_warp": ("update", "call"),  # the update hands warp2pi an array of bearings
    "h_at_measurement": ("update", "measurement Jacobian H"),
    "z_hat_plus_variances": ("update", "predicted measurement"),
    "numpy1_scalar": ("predict", "call"),  # with the numpy-2 hint naming the line
    "z_hat_from_measurement": ("update", "predicted measurement"),
    "unwrapped_bearing": ("update", "bearing wrapping"),
    "landmark_cov_without_pose": ("init_landmarks", "Jacobian L_p"),
    "constant_landmark_cov": ("init_landmarks", "Jacobian L_p"),
    "landmark_cov_plus_constant": ("init_landmarks", "landmark covariance"),
}
# The same correct filter under the other names students give warp2pi.
RENAMED_WARP2PI = ("wrap2pi", "wrapToPi", "wrap_to_pi", "warp_to_pi")


def corpus() -> list[tuple[str, str, tuple[str, str] | None]]:
    """(name, source, the expected first failure or None for a correct filter) of every test student:
    the correct ones (batch, sequential, each habit, warp2pi renamed) and each bug."""
    students = [("correct", CORRECT, None), ("sequential", SEQUENTIAL, None)]
    for habit in HABITS:
        students.append((habit, _applied(CORRECT, habit), None))
    for name in RENAMED_WARP2PI:
        students.append((f"named_{name}", CORRECT.replace("warp2pi", name), None))
    for bug in BUGS:
        source = SEQUENTIAL if bug == "stale_sequential_innovation" else CORRECT
        students.append((bug, _applied(source, bug), CAUSES[bug]))
    return students


def _applied(source: str, change: str) -> str:
    """``source`` with the bug or habit ``change`` (and its fix elsewhere, if it has one) applied."""
    fixes = {**HABIT_FIXES, **BUG_FIXES}
    for old, new in [{**BUGS, **HABITS}[change]] + ([fixes[change]] if change in fixes else []):
        assert source.count(old) == 1, (change, old)
        source = source.replace(old, new)
    return source
