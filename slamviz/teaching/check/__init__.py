"""``slamviz check``: a student's course functions run on small generated cases, compared with MODEL.md.

The student's functions return means and covariances only, so their Jacobians are inferred from
how the outputs answer chosen inputs, then compared entry by entry with central finite differences
of the model (``slamviz.models``):

- predict: P_pre[pose, map] = G P[pose, map] (MODEL.md "Motion"), so G = P_pre[pose, map] C^+ for a
  cross block C of full row rank; with P's pose rows and columns zero, P_pre[pose, pose] is the
  motion noise alone, which must be Rot(theta) R Rot(theta)^T.
- update: with P_pre = eps I the correction is linear and S = Q + O(eps) (MODEL.md "Update"), so
  dX/dz = eps H^T Q^-1: H = Q (dX/dz)^T / eps column by column, and X - X_pre = eps H^T Q^-1 nu gives
  the innovation, hence the student's z_hat. Batch and sequential updates agree to this order.
  Then, at a full P_pre and the student's own z_hat (zero innovation, so sequential equals batch),
  dX/dz must be K = P_pre H^T S^-1 and P = P_pre - K S K^T with the student's own H: the gain and
  covariance formulas are checked apart from H and z_hat, so one bug fails one check.
- init_landmarks: with one nonzero pose (sensor) variance s^2 at a time, a landmark's block is
  s^2 c c^T for the column c of L_p (L_z) (MODEL.md "Landmark initialisation"); probes with two
  variables at once fix the columns' relative signs (the overall sign shows in no covariance).

Cases are fixed (no randomness beyond a seeded covariance), so a report is reproducible.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from slamviz.core.filters import FilterConfig
from slamviz.core.models.course import (
    Sigmas,
    inverse_measure,
    measure,
    motion,
    rotation,
)
from slamviz.core.numerics import Matrix, Vector, wrap
from slamviz.teaching.student import StudentFailure, StudentFilter

SEED = 16833
R = Sigmas().R
Q = Sigmas().Q
POSE_COV = np.diag(np.square(FilterConfig().initial_pose_sigmas))
EPS = 1e-10  # P_pre = EPS I: S = Q (1 + O(1e-6)) with the course's Q
DELTA = 0.1  # measurement step of the H probes (the correction is affine in z)
GAIN_STEP = (
    1e-3  # measurement step of the gain probes at a full P_pre (central: sequential is exact to O(step^2))
)
RETURNS = {
    "warp2pi": "the wrapped angle, or an array of them of the input's shape",
    "init_landmarks": "k, landmarks (2k, 1) and landmark_cov (2k, 2k)",
    "predict": "X_pre (3+2k, 1) and P_pre (3+2k, 3+2k)",
    "update": "X (3+2k, 1) and P (3+2k, 3+2k)",
}


@dataclass(frozen=True)
class Finding:
    """One check of one student function: what was checked, whether it passed, where to look."""

    function: str
    check: str
    passed: bool
    message: str
    hint: str = ""
    details: str = ""  # the student's traceback when their code raised


def check_student(student: StudentFilter) -> tuple[Finding, ...]:
    """Every check of the four functions in the course's order. A call that raises or returns
    the wrong shapes is one failed ``call`` finding and ends the checks of that function only."""
    findings: list[Finding] = []
    for suite in (_warp2pi_checks, _init_landmarks_checks, _predict_checks, _update_checks):
        try:
            for finding in suite(student):
                findings.append(finding)
        except _CallFailed as stop:
            findings.append(stop.finding)
    return tuple(findings)


class _CallFailed(Exception):
    """Raised by ``_call``: ends one function's checks with ``finding``."""

    def __init__(self, finding: Finding) -> None:
        super().__init__(finding.message)
        self.finding = finding


def _call(student: StudentFilter, function: str, case: str, *args: object, shapes: tuple) -> object:
    """``student.call``; a ``StudentFailure`` becomes the function's failed ``call`` finding."""
    try:
        return student.call(function, *args, shapes=shapes)
    except StudentFailure as failure:
        hint = (
            "the traceback below is from your file"
            if failure.details
            else f"{function} must return {RETURNS[function]}, all finite"
        )
        message = f"{failure.message} (case: {case}); the other {function} checks were skipped"
        raise _CallFailed(Finding(function, "call", False, message, hint, failure.details)) from None


def _finding(function: str, check: str, problems: list[str], ok: str, hint: str) -> Finding:
    """Passed with the message ``ok`` when there are no problems, else failed naming them."""
    if not problems:
        return Finding(function, check, True, ok)
    shown = "; ".join(problems[:3]) + (f"; and {len(problems) - 3} more" if len(problems) > 3 else "")
    return Finding(function, check, False, shown, hint)


# -- numerics ----------------------------------------------------------------------------------


def _column(v: Vector) -> Matrix:
    return np.asarray(v, dtype=np.float64).reshape(-1, 1)


def _state_names(k: int) -> list[str]:
    return ["x", "y", "theta"] + [f"l{j}{axis}" for j in range(k) for axis in "xy"]


def _state_difference(a: Vector, b: Vector) -> Vector:
    """a - b with the heading difference wrapped (a student may or may not wrap theta)."""
    d = np.asarray(a, dtype=np.float64) - b
    d[2] = wrap(d[2])
    return d


def _measurement_difference(a: Vector, b: Vector) -> Vector:
    """a - b for stacked (beta, r) pairs with every bearing difference wrapped."""
    d = np.asarray(a, dtype=np.float64) - b
    d[0::2] = wrap(d[0::2])
    return d


def _measure_all(x: Vector, k: int) -> Vector:
    """The stacked z_hat = (beta_hat_j, r_hat_j) of all k landmarks (MODEL.md "Measurement")."""
    return np.concatenate([measure(x[:3], x[3 + 2 * j : 5 + 2 * j]) for j in range(k)])


def _jacobian(f: Callable[[Vector], Vector], x: Vector, difference=np.subtract, h: float = 1e-6) -> Matrix:
    """Central finite differences: column i is difference(f(x + h e_i), f(x - h e_i)) / 2h."""
    return np.column_stack([difference(f(x + h * e), f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


def _covariance(n: int) -> Matrix:
    """A full, well-conditioned covariance (fixed seed): pose sigmas ~0.1 m / 0.05 rad, landmarks ~0.3 m."""
    A = np.random.default_rng(SEED).normal(size=(n, n))
    sigmas = np.r_[0.1, 0.1, 0.05, np.full(n - 3, 0.3)]
    return sigmas[:, None] * (A @ A.T / n + 0.5 * np.eye(n)) * sigmas[None, :]


def _number(v: float) -> str:
    return f"{v:+.3f}" if v == 0 or abs(v) >= 0.01 else f"{v:+.3e}"


def _entry_problems(
    label: str, actual: Matrix, expected: Matrix, name: Callable[[int, int], str], atol: float, rtol: float
) -> list[str]:
    """'label[i, j] = name is a, expected e' for every entry outside atol + rtol |e|."""
    problems = []
    for i, j in np.argwhere(np.abs(actual - expected) > atol + rtol * np.abs(expected)):
        a, e = actual[i, j], expected[i, j]
        flipped = abs(e) > atol and abs(a + e) <= atol + rtol * abs(e)
        problems.append(
            f"{label}[{i}, {j}] = {name(i, j)} is {_number(a)}, expected {_number(e)}"
            + (" (wrong sign)" if flipped else "")
        )
    return problems


def _cov(names: list[str]) -> Callable[[int, int], str]:
    """Entry names of a covariance over the variables ``names``: cov(x, l0y)."""
    return lambda i, j: f"cov({names[i]}, {names[j]})"


def _covariance_findings(
    function: str, label: str, P: Matrix, names: list[str], hint: str
) -> Iterator[Finding]:
    """P = P^T to 1e-9 of its largest entry, and no eigenvalue of (P + P^T)/2 below -1e-9 of the largest
    (MODEL.md "State": P is symmetric positive semi-definite)."""
    scale = max(np.abs(P).max(), 1e-300)
    i, j = np.unravel_index(np.argmax(np.abs(P - P.T)), P.shape)
    problems = []
    if abs(P[i, j] - P[j, i]) > 1e-9 * scale:
        problems.append(
            f"{label}[{i}, {j}] = cov({names[i]}, {names[j]}) is {_number(P[i, j])} but "
            f"{label}[{j}, {i}] = cov({names[j]}, {names[i]}) is {_number(P[j, i])}"
        )
    yield _finding(function, "symmetric", problems, f"{label} is symmetric", hint)
    eigenvalues = np.linalg.eigvalsh((P + P.T) / 2)
    low = eigenvalues[0] < -1e-9 * max(abs(eigenvalues).max(), 1e-300)
    problems = (
        [f"{label} has the eigenvalue {_number(eigenvalues[0])} (largest {_number(eigenvalues[-1])})"]
        if low
        else []
    )
    yield _finding(
        function,
        "positive semi-definite",
        problems,
        f"{label} is positive semi-definite",
        "a covariance has no negative eigenvalue: look at the signs of what you subtract",
    )


# -- warp2pi -----------------------------------------------------------------------------------

ANGLES = (
    ("3*pi/2", 1.5 * np.pi),
    ("-3*pi/2", -1.5 * np.pi),
    ("7", 7.0),
    ("-7", -7.0),
    ("pi/4", np.pi / 4),
    ("pi", np.pi),
    ("-0.5", -0.5),
)
WRAP_HINT = "(angle + np.pi) % (2 * np.pi) - np.pi wraps floats and numpy arrays alike"


def _wrap_problems(labels: list[str], values: Vector, outputs: Vector) -> list[str]:
    """Outputs outside [-pi, pi] or not the same angle as the input (pi and -pi both accepted)."""
    return [
        f"warp2pi({label}) is {out:+.4f}, expected {float(wrap(a)):+.4f}"
        for label, a, out in zip(labels, values, outputs)
        if not (-np.pi - 1e-9 <= out <= np.pi + 1e-9 and abs(wrap(out - a)) < 1e-9)
    ]


def _warp2pi_checks(student: StudentFilter) -> Iterator[Finding]:
    labels, values = [label for label, _ in ANGLES], np.array([a for _, a in ANGLES])
    outputs = [
        float(_call(student, "warp2pi", f"warp2pi({label})", float(a), shapes=((),))) for label, a in ANGLES
    ]
    yield _finding(
        "warp2pi",
        "float angles",
        _wrap_problems(labels, values, outputs),
        f"floats wrap into [-pi, pi] ({', '.join(labels)})",
        WRAP_HINT,
    )
    column = _column(values)
    out = _call(student, "warp2pi", f"a {column.shape} column of angles", column, shapes=(column.shape,))
    yield _finding(
        "warp2pi",
        "array of angles",
        _wrap_problems(labels, values, out[:, 0]),
        f"a {column.shape} column of angles wraps element by element",
        WRAP_HINT,
    )


# -- init_landmarks ----------------------------------------------------------------------------

INIT_POSE = np.array([1.0, -0.5, 0.7])
INIT_Z = np.array([0.3, 2.0, -1.2, 3.5, 2.6, 4.0])  # (beta, r) of 3 landmarks
PROBE_SIGMA = 0.1
L_P_TEXT = "L_p = [[1, 0, -r sin(theta+beta)], [0, 1, r cos(theta+beta)]]"
L_Z_TEXT = "L_z = [[-r sin(theta+beta), cos(theta+beta)], [r cos(theta+beta), sin(theta+beta)]]"


def _init_landmarks_checks(student: StudentFilter) -> Iterator[Finding]:
    k = len(INIT_Z) // 2
    zs = INIT_Z.reshape(k, 2)
    names = _state_names(k)[3:]
    shapes = ((), (2 * k, 1), (2 * k, 2 * k))

    def initialise(case: str, measure_cov: Matrix, pose_cov: Matrix) -> tuple:
        return _call(
            student,
            "init_landmarks",
            case,
            _column(INIT_Z),
            measure_cov,
            _column(INIT_POSE),
            pose_cov,
            shapes=shapes,
        )

    k_out, landmarks, cov = initialise("k = 3, the course's pose and sensor covariances", Q, POSE_COV)
    expected = np.concatenate([inverse_measure(INIT_POSE, z) for z in zs])
    problems = [] if k_out == k else [f"k is {k_out:g}, expected {k}"]
    problems += [
        f"landmarks[{i}] ({names[i]}) is {landmarks[i, 0]:+.4f}, expected {expected[i]:+.4f}"
        for i in np.flatnonzero(np.abs(landmarks[:, 0] - expected) > 1e-9)
    ]
    yield _finding(
        "init_landmarks",
        "landmark means",
        problems,
        "k and the landmarks match l = (x + r cos(theta + beta), y + r sin(theta + beta))",
        'l = (x + r cos(theta + beta), y + r sin(theta + beta)), landmark i from measure[2i], measure[2i+1] (MODEL.md "Landmark initialisation")',
    )

    L_p = [_jacobian(lambda p, z=z: inverse_measure(p, z), INIT_POSE) for z in zs]
    L_z = [_jacobian(lambda z: inverse_measure(INIT_POSE, z), z) for z in zs]

    def blocks(cov_of: Callable[[Matrix], Matrix]) -> Callable[[Matrix], list[Matrix]]:
        return lambda S: [cov_of(S)[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] for j in range(k)]

    pose_probe = blocks(
        lambda S: initialise("one pose variance at a time, no sensor noise", np.zeros((2, 2)), S)[2]
    )
    sensor_probe = blocks(
        lambda S: initialise("one sensor variance at a time, a certain pose", S, np.zeros((3, 3)))[2]
    )
    for label, expected_factors, probe, inputs, text in (
        ("L_p", L_p, pose_probe, ("x", "y", "theta"), L_P_TEXT),
        ("L_z", L_z, sensor_probe, ("beta", "r"), L_Z_TEXT),
    ):
        inferred = _infer_factors(probe, expected_factors)
        problems = [
            p
            for j in range(k)
            for p in _entry_problems(
                label,
                inferred[j],
                expected_factors[j],
                lambda i, m, j=j: f"d(l{j}{'xy'[i]})/d({inputs[m]})",
                1e-6,
                1e-6,
            )
        ]
        yield _finding(
            "init_landmarks",
            f"Jacobian {label}",
            problems,
            f"Jacobian {label} (inferred from the landmark covariance) matches finite differences",
            f'{text} (MODEL.md "Landmark initialisation"); inferred up to an overall sign, which no covariance shows',
        )

    problems = []
    kinds = set()
    for a in range(k):
        for b in range(a + 1, k):
            off = cov[2 * a : 2 * a + 2, 2 * b : 2 * b + 2]
            exact = L_p[a] @ POSE_COV @ L_p[b].T
            tol = 1e-9 * np.abs(cov).max()
            kind = (
                "zero" if np.abs(off).max() <= tol else "exact" if np.abs(off - exact).max() <= tol else None
            )
            kinds.add(kind)
            if kind is None:
                problems.append(
                    f"landmark_cov[{2 * a}:{2 * a + 2}, {2 * b}:{2 * b + 2}] (landmarks {a} and {b}) "
                    f"is neither zero nor L_p,{a} P_pose L_p,{b}^T"
                )
    chosen = {"zero": "zero, as in the course's run", "exact": "the exact L_p,i P_pose L_p,j^T"}
    yield _finding(
        "init_landmarks",
        "cross-covariance",
        problems,
        "covariances between landmarks are "
        + (chosen[kinds.pop()] if kinds in ({"zero"}, {"exact"}) else "each zero or exact"),
        'between landmarks i and j: zero (the course) or L_p,i P_pose L_p,j^T (MODEL.md "Landmark initialisation")',
    )
    yield from _covariance_findings(
        "init_landmarks",
        "landmark_cov",
        cov,
        names,
        "landmark_cov = its transpose: each block L_p P L_p^T + L_z Q L_z^T is symmetric",
    )


def _infer_factors(blocks_of: Callable[[Matrix], list[Matrix]], expected: list[Matrix]) -> list[Matrix]:
    """Each landmark's J (2 x m) with block_j(S) = J S J^T, from rank-one probes S.

    s^2 e_i e_i^T gives s^2 c_i c_i^T (column i up to its sign); s^2 (e_a + e_i)(e_a + e_i)^T tells
    c_a + c_i from c_a - c_i, fixing each column's sign relative to the largest column a. The
    overall sign is taken as the expected J's.
    """
    m, s2 = expected[0].shape[1], PROBE_SIGMA**2
    unit = np.eye(m)
    single = [blocks_of(s2 * np.outer(unit[i], unit[i])) for i in range(m)]
    pairs = {
        (a, b): blocks_of(s2 * np.outer(unit[a] + unit[b], unit[a] + unit[b]))
        for a in range(m)
        for b in range(a + 1, m)
    }
    factors = []
    for j, want in enumerate(expected):
        cols = [_rank_one_factor(single[i][j] / s2) for i in range(m)]
        a = int(np.argmax([np.linalg.norm(c) for c in cols]))
        for i in set(range(m)) - {a}:
            both = pairs[min(a, i), max(a, i)][j] / s2
            plus, minus = cols[a] + cols[i], cols[a] - cols[i]
            if np.linalg.norm(both - np.outer(minus, minus)) < np.linalg.norm(both - np.outer(plus, plus)):
                cols[i] = -cols[i]
        J = np.column_stack(cols)
        factors.append(J if np.linalg.norm(J - want) <= np.linalg.norm(J + want) else -J)
    return factors


def _rank_one_factor(B: Matrix) -> Vector:
    """c with c c^T nearest the symmetric part of B: its leading eigenvector, scaled."""
    w, V = np.linalg.eigh((B + B.T) / 2)
    return np.sqrt(max(w[-1], 0.0)) * V[:, -1]


# -- predict -----------------------------------------------------------------------------------

PREDICT_X = np.array([1.0, 2.0, 0.6, 4.0, 3.0, -1.0, 5.0])  # pose and 2 landmarks
CONTROL = (1.5, 0.4)
G_TEXT = "G = [[1, 0, -d sin(theta)], [0, 1, d cos(theta)], [0, 0, 1]], theta before the move"


def _predict_checks(student: StudentFilter) -> Iterator[Finding]:
    x, (d, alpha) = PREDICT_X, CONTROL
    n = len(x)
    k = (n - 3) // 2
    names = _state_names(k)
    shapes = ((n, 1), (n, n))
    P = _covariance(n)
    quiet = P.copy()
    quiet[:3, :] = quiet[:, :3] = 0.0

    def predict(case: str, P_in: Matrix) -> tuple:
        return _call(student, "predict", case, _column(x), P_in, _column([d, alpha]), R, k, shapes=shapes)

    X_pre, P_pre = predict(f"k = {k}, d = {d}, alpha = {alpha}, a full P", P)
    _, P_noise = predict("the same with P's pose rows and columns zero", quiet)

    expected = np.concatenate([motion(x[:3], d, alpha), x[3:]])
    wrong = np.flatnonzero(np.abs(_state_difference(X_pre[:, 0], expected)) > 1e-9)
    problems = [f"X_pre[{i}] ({names[i]}) is {X_pre[i, 0]:+.4f}, expected {expected[i]:+.4f}" for i in wrong]
    yield _finding(
        "predict",
        "mean",
        problems,
        "X_pre moves the pose by x += d cos(theta), y += d sin(theta), theta += alpha and keeps the landmarks",
        "predict moves the pose only, never a landmark"
        if (wrong >= 3).any()
        else "x' = x + d cos(theta), y' = y + d sin(theta), theta' = theta + alpha, with theta before the move (MODEL.md \"Motion\")",
    )

    G = P_pre[:3, 3:] @ np.linalg.pinv(P[:3, 3:])
    G_fd = _jacobian(lambda p: motion(p, d, alpha), x[:3])
    if np.allclose(G, np.eye(3), atol=1e-9) and not np.allclose(G_fd, np.eye(3), atol=1e-9):
        problems = [
            "P_pre[pose, map] is P[pose, map] unchanged: the pose-landmark block must become G P[pose, map]"
        ]
    else:
        pose_names = ("x", "y", "theta")
        problems = _entry_problems(
            "G", G, G_fd, lambda i, j: f"d({pose_names[i]}')/d({pose_names[j]})", 1e-6, 1e-6
        )
    yield _finding(
        "predict",
        "motion Jacobian G",
        problems,
        "motion Jacobian G (inferred from P_pre[pose, map] = G P[pose, map]) matches finite differences",
        f'{G_TEXT}; P_pre[pose, map] = G P[pose, map] (MODEL.md "Motion")',
    )

    yield _noise_finding(P_noise[:3, :3], x[2], alpha, names)

    candidates = [J @ P[:3, :3] @ J.T + P_noise[:3, :3] for J in (G, G_fd)]  # your G, or the model's
    problems = min(
        (
            _entry_problems("P_pre", P_pre[:3, :3], own, _cov(names), 1e-9 * np.abs(own).max(), 1e-8)
            for own in candidates
        ),
        key=len,
    )
    yield _finding(
        "predict",
        "pose covariance",
        problems,
        "P_pre[pose, pose] = G P[pose, pose] G^T + motion noise (with your noise)",
        'P_pre[pose, pose] = G P[pose, pose] G^T + R_world: G on both sides (MODEL.md "Motion")',
    )

    unchanged = P_pre.copy()
    unchanged[3:, 3:] = P[3:, 3:]
    problems = _entry_problems("P_pre", P_pre, unchanged, _cov(names), 1e-12 * np.abs(P).max(), 1e-12)
    yield _finding(
        "predict",
        "landmark block",
        problems,
        "P_pre[map, map] is P[map, map] unchanged",
        "predict changes only the 3 pose rows and columns of P; the landmark block stays as it is",
    )
    yield from _covariance_findings(
        "predict",
        "P_pre",
        P_pre,
        names,
        "P_pre = its transpose: with P_pre[:3, 3:] = G P[:3, 3:] also set P_pre[3:, :3] to its transpose",
    )


def _noise_finding(noise: Matrix, theta: float, alpha: float, names: list[str]) -> Finding:
    """With P's pose rows and columns zero, P_pre[pose, pose] = Rot(theta) R Rot(theta)^T (MODEL.md "Motion")."""
    expected = rotation(theta) @ R @ rotation(theta).T
    tol = 1e-9 * np.abs(expected).max()

    def near(M: Matrix) -> bool:
        return bool(np.abs(noise - M).max() <= tol)

    if near(expected):
        problems = []
    elif near(R):
        problems = [
            "P_pre[pose, pose] is control_cov as given: the motion noise is not rotated into the world frame"
        ]
    elif near(rotation(theta + alpha) @ R @ rotation(theta + alpha).T):
        problems = [
            "the motion noise is rotated with the heading after the move (theta + alpha), not before it"
        ]
    elif near(rotation(theta).T @ R @ rotation(theta)):
        problems = [
            "the motion noise is rotated the wrong way: Rot(theta)^T R Rot(theta) instead of Rot(theta) R Rot(theta)^T"
        ]
    else:
        problems = _entry_problems("P_pre", noise, expected, _cov(names), tol, 1e-9)
    return _finding(
        "predict",
        "motion noise",
        problems,
        "motion noise is R rotated into the world frame, Rot(theta) R Rot(theta)^T",
        "R_world = Rot(theta) R Rot(theta)^T, Rot(theta) = [[c, -s, 0], [s, c, 0], [0, 0, 1]], "
        'theta before the move, added to the pose block only (MODEL.md "Motion")',
    )


# -- update ------------------------------------------------------------------------------------

UPDATE_X = np.array([0.5, -0.3, 0.4, 3.0, 1.0, -1.0, 2.5, 1.5, -2.5])  # bearings far from +-pi
H_HINTS = {
    ("bearing", "pose"): "look at the pose part of your H row for the bearing: [dy/q, -dx/q, -1]",
    ("range", "pose"): "look at the pose part of your H row for the range: [-dx/sqrt(q), -dy/sqrt(q), 0]",
    ("bearing", "landmark"): "look at the landmark part of your H row for the bearing: [-dy/q, dx/q]",
    ("range", "landmark"): "look at the landmark part of your H row for the range: [dx/sqrt(q), dy/sqrt(q)]",
}


def _wrap_case() -> Vector:
    """A pose with landmarks just inside +pi and -pi of its heading, and one ahead."""
    pose = np.array([0.5, -0.3, 0.3])
    rays = ((np.pi - 0.01, 3.0), (-np.pi + 0.01, 4.0), (0.5, 2.5))
    return np.concatenate(
        [pose] + [pose[:2] + r * np.array([np.cos(pose[2] + b), np.sin(pose[2] + b)]) for b, r in rays]
    )


def _update_checks(student: StudentFilter) -> Iterator[Finding]:
    x = UPDATE_X
    n = len(x)
    k = (n - 3) // 2
    names = _state_names(k)
    z_names = [f"{kind} of landmark {j}" for j in range(k) for kind in ("bearing", "range")]
    Q_big = np.kron(np.eye(k), Q)
    shapes = ((n, 1), (n, n))

    def correct(case: str, state: Vector, P: Matrix, z: Vector) -> tuple:
        X, P_out = _call(student, "update", case, _column(state), P, _column(z), Q, k, shapes=shapes)
        return X[:, 0], P_out

    tiny = EPS * np.eye(n)
    z0 = _measure_all(x, k) + np.tile([0.02, -0.05], k)
    case = f"k = {k}, P_pre = {EPS:g} I, the course's Q"
    X0, _ = correct(case, x, tiny, z0)
    M = np.column_stack(
        [
            _state_difference(
                correct(case, x, tiny, z0 + DELTA * e)[0], correct(case, x, tiny, z0 - DELTA * e)[0]
            )
            / (2 * DELTA * EPS)
            for e in np.eye(2 * k)
        ]
    )
    H = Q_big @ M.T
    yield _jacobian_finding(
        H, _jacobian(lambda s: _measure_all(s, k), x, _measurement_difference), names, z_names
    )

    z_model = _measure_all(x, k)
    if np.linalg.matrix_rank(M, tol=1e-6 * np.abs(M).max()) < 2 * k:
        z_hat = z_model
        problems = [
            "cannot be inferred: your correction does not tell the 2k measurement components apart (see H)"
        ]
        hint = "fix H first"
    else:
        z_hat = z0 - np.linalg.lstsq(M, _state_difference(X0, x) / EPS, rcond=None)[0]
        wrong = np.flatnonzero(np.abs(_measurement_difference(z_hat, z_model)) > 1e-5)
        shown = np.where(np.arange(2 * k) % 2 == 0, wrap(z_hat), z_hat)
        problems = [
            f"z_hat[{i}] ({z_names[i]}) is {shown[i]:+.4f}, expected {z_model[i]:+.4f}" for i in wrong
        ]
        hint = (
            "beta_hat = wrap(atan2(dy, dx) - theta), r_hat = sqrt(dx^2 + dy^2), dx = l_x - x, dy = l_y - y "
            '(MODEL.md "Measurement")'
        )
    yield _finding(
        "update",
        "predicted measurement",
        problems,
        f"predicted measurements z_hat (inferred from the correction at P_pre = {EPS:g} I) match the model",
        hint,
    )

    P_full = _covariance(n)
    yield _wrapping_finding(correct, P_full, k)

    case = "a full P_pre, measure = your own z_hat (zero innovation)"
    _, P_post = correct(case, x, P_full, z_hat)
    gain = np.column_stack(
        [
            _state_difference(
                correct(case, x, P_full, z_hat + GAIN_STEP * e)[0],
                correct(case, x, P_full, z_hat - GAIN_STEP * e)[0],
            )
            / (2 * GAIN_STEP)
            for e in np.eye(2 * k)
        ]
    )
    S = H @ P_full @ H.T + Q_big
    K = P_full @ H.T @ np.linalg.inv(S)
    problems = _entry_problems(
        "K", gain, K, lambda i, m: f"d({names[i]})/d({z_names[m]})", 1e-5 * np.abs(K).max(), 1e-4
    )
    yield _finding(
        "update",
        "Kalman gain",
        problems,
        "Kalman gain K = P_pre H^T S^-1 (inferred as dX/dz, with your H) holds for a full P_pre",
        "X = X_pre + K nu, K = P_pre H^T S^-1, S = H P_pre H^T + Q (one Q per landmark); landmark by "
        'landmark, each innovation is taken at the state the previous update left (MODEL.md "Update")',
    )
    expected = P_full - K @ S @ K.T
    problems = _entry_problems("P", P_post, expected, _cov(names), 1e-5 * np.abs(P_full).max(), 1e-4)
    yield _finding(
        "update",
        "covariance update",
        problems,
        "covariance update P = (I - K H) P_pre (with your H) holds for a full P_pre",
        "P = (I - K H) P_pre, K = P_pre H^T S^-1, S = H P_pre H^T + Q; "
        'landmark by landmark, each update starts from the P the previous one left (MODEL.md "Update")',
    )
    yield from _covariance_findings(
        "update", "P", P_post, names, "P = its transpose: P_pre - K S K^T is symmetric by construction"
    )


def _jacobian_finding(H: Matrix, expected: Matrix, names: list[str], z_names: list[str]) -> Finding:
    """The inferred H (2k x n) against finite differences of the stacked z_hat, entry by entry."""

    def entry(i: int, m: int) -> str:
        return f"d({z_names[i]})/d({names[m]})"

    problems = _entry_problems("H", H, expected, entry, 1e-5, 1e-4)
    hint = ""
    too_large = np.abs(H).max() / np.abs(expected).max()
    if too_large > 100:
        problems = [
            f"your correction at P_pre = {EPS:g} I is {too_large:.3g} times too large for the "
            "model's H (there dX/dz = P_pre H^T Q^-1): is measure_cov missing from S?"
        ]
        hint = 'S = H P_pre H^T + Q, one Q per landmark (MODEL.md "Update")'
    elif problems and not _entry_problems("H", -H, expected, entry, 1e-5, 1e-4):
        problems = [
            f"every entry of H has the wrong sign ({problems[0]}): is your innovation z_hat - z instead of z - z_hat?"
        ]
        hint = 'nu = z - z_hat, bearing wrapped; X = X_pre + K nu (MODEL.md "Update")'
    elif problems:
        i, m = np.argwhere(np.abs(H - expected) > 1e-5 + 1e-4 * np.abs(expected))[0]
        j, kind = i // 2, z_names[i].split()[0]
        part = "pose" if m < 3 else "landmark" if (m - 3) // 2 == j else None
        hint = (
            f'{H_HINTS[kind, part]}, with dx = l_x - x, dy = l_y - y, q = dx^2 + dy^2 (MODEL.md "Measurement")'
            if part
            else f"landmark {j}'s rows of H are zero outside the pose columns and its own columns {3 + 2 * j}, {4 + 2 * j}"
        )
    return _finding(
        "update",
        "measurement Jacobian H",
        problems,
        f"measurement Jacobian H (inferred from the correction at P_pre = {EPS:g} I) matches finite differences",
        hint,
    )


def _wrapping_finding(correct: Callable[..., tuple], P: Matrix, k: int) -> Finding:
    """Bearing innovations are wrapped (MODEL.md "Measurement"): stepping a measured bearing across
    +-pi must change the correction as much as the same step away from it (the update is affine in z)."""
    x = _wrap_case()
    z_model = _measure_all(x, k)
    jumps = []
    for j in (0, 1):
        side = np.sign(z_model[2 * j])
        bearings = [float(wrap(z_model[2 * j] + side * step)) for step in (-0.06, -0.02, 0.02)]
        results = []
        for b in bearings:
            z = z_model.copy()
            z[2 * j] = b
            results.append(
                correct(f"landmark {j} predicted at bearing {z_model[2 * j]:+.4f}, a full P_pre", x, P, z)[0]
            )
        away, across = _state_difference(results[1], results[0]), _state_difference(results[2], results[1])
        if np.linalg.norm(across - away) > 0.1 * np.linalg.norm(away) + 1e-12:
            factor = np.linalg.norm(across) / max(np.linalg.norm(away), 1e-300)
            jumps.append(
                f"landmark {j}, predicted at {z_model[2 * j]:+.4f}, measured {bearings[1]:+.4f} then "
                f"{bearings[2]:+.4f}: {factor:.3g} times"
            )
    problems = (
        [
            f"stepping a measured bearing 0.04 rad across +-pi changed your result far more than the same "
            f"step away from it ({'; '.join(jumps)}): the bearing innovation is not wrapped"
        ]
        if jumps
        else []
    )
    return _finding(
        "update",
        "bearing wrapping",
        problems,
        "bearing innovations are wrapped (a measurement across +-pi from the prediction corrects a little)",
        'wrap the bearing of every innovation: nu[0::2] = warp2pi(nu[0::2]) (MODEL.md "Update")',
    )
