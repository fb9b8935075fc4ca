"""init_landmarks: the landmarks and their covariance, L_p and L_z inferred from it (docs/model.md "Landmark initialisation")."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator

import numpy as np

from slamviz.core.models.course import inverse_measure
from slamviz.core.numerics import Matrix, Vector, jacobian
from slamviz.teaching.check import probes
from slamviz.teaching.check.findings import Finding, call, finding
from slamviz.teaching.check.beyond import notes_beyond
from slamviz.teaching.student import StudentFilter

INIT_POSE = np.array([1.0, -0.5, 0.7])
PROBE_SIGMA = 0.1
L_P_TEXT = "L_p = [[1, 0, -r sin(theta+beta)], [0, 1, r cos(theta+beta)]]"
L_Z_TEXT = "L_z = [[-r sin(theta+beta), cos(theta+beta)], [r cos(theta+beta), sin(theta+beta)]]"

FUNCTION = "init_landmarks"
#: The checks in the course's setting, in order (a grade's tests).
CHECKS = (
    "landmark means",
    "Jacobian L_p",
    "Jacobian L_z",
    "cross-covariance",
    "landmark covariance",
    "symmetric",
    "positive semi-definite",
)


def checks(student: StudentFilter, setting: probes.Setting) -> Iterator[Finding]:
    k = setting.k
    zs = probes.landmark_rays(k)
    init_z = zs.ravel()
    names = probes.names_of(k)[3:]
    shapes = ((), (2 * k, 1), (2 * k, 2 * k))

    def initialise(case: str, measure_cov: Matrix, pose_cov: Matrix) -> tuple:
        return call(
            student,
            "init_landmarks",
            case,
            probes.column(init_z),
            measure_cov,
            probes.column(INIT_POSE),
            pose_cov,
            shapes=shapes,
        )

    k_out, landmarks, cov = initialise(
        f"k = {k}, the setting's pose and sensor covariances", setting.Q, setting.pose_cov
    )
    expected = np.concatenate([inverse_measure(INIT_POSE, z) for z in zs])
    problems = [] if k_out == k else [f"k is {k_out:g}, expected {k}"]
    problems += [
        f"landmarks[{i}] ({names[i]}) is {landmarks[i, 0]:+.4f}, expected {expected[i]:+.4f}"
        for i in np.flatnonzero(np.abs(landmarks[:, 0] - expected) > 1e-9)
    ]
    yield finding(
        "init_landmarks",
        "landmark means",
        problems,
        "k and the landmarks match l = (x + r cos(theta + beta), y + r sin(theta + beta))",
        'l = (x + r cos(theta + beta), y + r sin(theta + beta)), landmark i from measure[2i], measure[2i+1] (docs/model.md "Landmark initialisation")',
    )

    L_p = [jacobian(lambda p, z=z: inverse_measure(p, z), INIT_POSE) for z in zs]
    L_z = [jacobian(lambda z: inverse_measure(INIT_POSE, z), z) for z in zs]

    def blocks(cov_of: Callable[[Matrix], Matrix]) -> Callable[[Matrix], list[Matrix]]:
        return lambda S: [cov_of(S)[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] for j in range(k)]

    # What the covariance holds with no noise at all (the course: nothing), taken from each probe,
    # so that a constant part is named as such and not read as a Jacobian.
    constant = blocks(lambda _: initialise("no pose or sensor noise", np.zeros((2, 2)), np.zeros((3, 3)))[2])(None)

    def response(cov_of: Callable[[Matrix], Matrix]) -> Callable[[Matrix], list[Matrix]]:
        return lambda S: [b - c for b, c in zip(blocks(cov_of)(S), constant)]

    pose_probe = response(lambda S: initialise("one pose variance at a time, no sensor noise", np.zeros((2, 2)), S)[2])
    sensor_probe = response(lambda S: initialise("one sensor variance at a time, a certain pose", S, np.zeros((3, 3)))[2])
    yours = {}
    for label, expected_factors, probe, inputs, text, argument in (
        ("L_p", L_p, pose_probe, ("x", "y", "theta"), L_P_TEXT, "init_pose_cov"),
        ("L_z", L_z, sensor_probe, ("beta", "r"), L_Z_TEXT, "init_measure_cov"),
    ):
        inferred = yours[label] = _infer_factors(probe, expected_factors)
        if all(np.abs(factor).max() <= 1e-12 for factor in inferred):  # never formed: no entries to compare
            term = "L_p P_pose L_p^T" if label == "L_p" else "L_z Q L_z^T"
            problems = [f"landmark_cov does not change with {argument}: it holds no {term} term"
                        + _constant_text(constant)]
        else:
            problems = [
                p
                for j in range(k)
                for p in probes.entry_problems(
                    label,
                    inferred[j],
                    expected_factors[j],
                    lambda i, m, j=j: f"d(L{j}.{'xy'[i]})/d({inputs[m]})",
                    1e-6,
                    1e-6,
                )
            ]
        yield finding(
            "init_landmarks",
            f"Jacobian {label}",
            problems,
            f"Jacobian {label} (inferred from the landmark covariance) matches finite differences",
            f'{text} (docs/model.md "Landmark initialisation"); inferred up to an overall sign, which no covariance shows',
        )

    problems = []
    kinds = set()
    for a in range(k):
        for b in range(a + 1, k):
            off = cov[2 * a : 2 * a + 2, 2 * b : 2 * b + 2]
            exact = L_p[a] @ setting.pose_cov @ L_p[b].T
            tol = 1e-9 * np.abs(cov).max()
            kind = "zero" if np.abs(off).max() <= tol else "exact" if np.abs(off - exact).max() <= tol else None
            kinds.add(kind)
            if kind is None:
                problems.append(
                    f"landmark_cov[{2 * a}:{2 * a + 2}, {2 * b}:{2 * b + 2}] (landmarks {a} and {b}) "
                    f"is neither zero nor L_p,{a} P_pose L_p,{b}^T"
                )
    chosen = {"zero": "zero, as in the course's run", "exact": "the exact L_p,i P_pose L_p,j^T"}
    yield finding(
        "init_landmarks",
        "cross-covariance",
        problems,
        "covariances between landmarks are "
        + (chosen[kinds.pop()] if kinds in ({"zero"}, {"exact"}) else "each zero or exact"),
        'between landmarks i and j: zero (the course) or L_p,i P_pose L_p,j^T (docs/model.md "Landmark initialisation")',
    )
    yield _block_finding(cov, yours["L_p"], yours["L_z"], constant, setting)
    yield from probes.covariance_findings(
        "init_landmarks",
        "landmark_cov",
        cov,
        names,
        "landmark_cov = its transpose: each block L_p P L_p^T + L_z Q L_z^T is symmetric",
    )


notes = notes_beyond(checks)


def _infer_factors(blocks_of: Callable[[Matrix], list[Matrix]], expected: list[Matrix]) -> list[Matrix]:
    """Each landmark's J (2 x m) with block_j(S) = J S J^T, from diagonal probes S = s^2 e_i e_i^T:
    each gives s^2 c_i c_i^T, so column i up to its sign, taken as the expected column's. (Only
    correlated S tell the columns' relative signs; the "landmark covariance" check uses them.)"""
    m, s2 = expected[0].shape[1], PROBE_SIGMA**2
    unit = np.eye(m)
    single = [blocks_of(s2 * np.outer(unit[i], unit[i])) for i in range(m)]
    factors = []
    for j, want in enumerate(expected):
        cols = [_rank_one_factor(single[i][j] / s2) for i in range(m)]
        cols = [c if np.linalg.norm(c - w) <= np.linalg.norm(c + w) else -c for c, w in zip(cols, want.T)]
        factors.append(np.column_stack(cols))
    return factors


def _rank_one_factor(B: Matrix) -> Vector:
    """c with c c^T nearest the symmetric part of B: its leading eigenvector, scaled."""
    w, V = np.linalg.eigh((B + B.T) / 2)
    return np.sqrt(max(w[-1], 0.0)) * V[:, -1]


def _constant_text(constant: list[Matrix]) -> str:
    """What the student's covariance holds with no noise, when it holds something ("" if nothing)."""
    scale = max(np.abs(c).max() for c in constant)
    if scale <= 1e-12:
        return ""
    return f" (with no pose or sensor noise landmark 0's block is still {np.round(constant[0], 6).tolist()})"


def _block_finding(cov: Matrix, L_p: list[Matrix], L_z: list[Matrix], constant: list[Matrix],
                   setting: probes.Setting) -> Finding:
    """Each landmark's block is L_p P_pose L_p^T + L_z Q L_z^T (docs/model.md "Landmark initialisation")
    with the student's own L_p and L_z (inferred, each column up to its sign), so that a wrong
    Jacobian fails its own check only; with correlated P_pose or Q, a block that uses only their
    diagonals, or a Jacobian column of the wrong sign (which diagonal noise cannot show), is named,
    and so is a ``constant`` part (the blocks with no noise at all)."""
    P_pose, Q = setting.pose_cov, setting.Q

    def blocks(P: Matrix, R: Matrix, flip_p: Vector, flip_z: Vector) -> list[Matrix]:
        return [(Lp * flip_p) @ P @ (Lp * flip_p).T + (Lz * flip_z) @ R @ (Lz * flip_z).T for Lp, Lz in zip(L_p, L_z)]

    actual = [cov[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] for j in range(len(L_p))]

    def matches(candidate: list[Matrix]) -> bool:
        return all(np.abs(a - c).max() <= 1e-9 * max(np.abs(c).max(), 1e-300) for a, c in zip(actual, candidate))

    ones_p, ones_z = np.ones(3), np.ones(2)
    problems: list[str] = []
    if matches(blocks(P_pose, Q, ones_p, ones_z)):
        pass
    elif (text := _constant_text(constant)) and matches(
        [b + c for b, c in zip(blocks(P_pose, Q, ones_p, ones_z), constant)]
    ):
        problems = ["adds a constant to each landmark's block, which L_p P_pose L_p^T + L_z Q L_z^T does not" + text]
    elif matches(blocks(np.diag(np.diag(P_pose)), np.diag(np.diag(Q)), ones_p, ones_z)):
        problems = ["uses only the diagonals of init_pose_cov and init_measure_cov"]
    else:
        flips = [(p, z) for p in _sign_patterns(3) for z in _sign_patterns(2)]
        flipped = next(((p, z) for p, z in flips if matches(blocks(P_pose, Q, p, z))), None)
        if flipped is not None:
            columns = [f"L_p's column for {v}" for v, f in zip(("x", "y", "theta"), flipped[0]) if f < 0]
            columns += [f"L_z's column for {v}" for v, f in zip(("beta", "r"), flipped[1]) if f < 0]
            problems = [f"{' and '.join(columns)} has the wrong sign (relative to the others)"]
        else:
            expected = blocks(P_pose, Q, ones_p, ones_z)
            j = max(range(len(actual)), key=lambda j: np.abs(actual[j] - expected[j]).max())
            problems = [
                f"landmark {j}'s block is {np.round(actual[j], 6).tolist()}, expected {np.round(expected[j], 6).tolist()}"
            ]
    return finding(
        "init_landmarks",
        "landmark covariance",
        problems,
        "each landmark's covariance is L_p P_pose L_p^T + L_z Q L_z^T (with your L_p and L_z)",
        f'each block L_p P_pose L_p^T + L_z Q L_z^T with the whole matrices, {L_P_TEXT}, {L_Z_TEXT} (docs/model.md "Landmark initialisation")',
    )


def _sign_patterns(m: int) -> list[Vector]:
    """Column sign patterns of an m-column Jacobian that a covariance tells apart (first column +1)."""
    return [np.array((1.0, *signs)) for signs in itertools.product((1.0, -1.0), repeat=m - 1)]
