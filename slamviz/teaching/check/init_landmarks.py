"""init_landmarks: the landmarks and their covariance, L_p and L_z inferred from it (MODEL.md "Landmark initialisation")."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from slamviz.core.models.course import inverse_measure
from slamviz.core.numerics import Matrix, Vector, jacobian
from slamviz.teaching.check import probes
from slamviz.teaching.check.findings import Finding, call, finding
from slamviz.teaching.student import StudentFilter

INIT_POSE = np.array([1.0, -0.5, 0.7])
INIT_Z = np.array([0.3, 2.0, -1.2, 3.5, 2.6, 4.0])  # (beta, r) of 3 landmarks
PROBE_SIGMA = 0.1
L_P_TEXT = "L_p = [[1, 0, -r sin(theta+beta)], [0, 1, r cos(theta+beta)]]"
L_Z_TEXT = "L_z = [[-r sin(theta+beta), cos(theta+beta)], [r cos(theta+beta), sin(theta+beta)]]"


def checks(student: StudentFilter, setting: probes.Setting) -> Iterator[Finding]:
    k = len(INIT_Z) // 2
    zs = INIT_Z.reshape(k, 2)
    names = probes.names_of(k)[3:]
    shapes = ((), (2 * k, 1), (2 * k, 2 * k))

    def initialise(case: str, measure_cov: Matrix, pose_cov: Matrix) -> tuple:
        return call(
            student,
            "init_landmarks",
            case,
            probes.column(INIT_Z),
            measure_cov,
            probes.column(INIT_POSE),
            pose_cov,
            shapes=shapes,
        )

    k_out, landmarks, cov = initialise("k = 3, the course's pose and sensor covariances", setting.Q, setting.pose_cov)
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
        'l = (x + r cos(theta + beta), y + r sin(theta + beta)), landmark i from measure[2i], measure[2i+1] (MODEL.md "Landmark initialisation")',
    )

    L_p = [jacobian(lambda p, z=z: inverse_measure(p, z), INIT_POSE) for z in zs]
    L_z = [jacobian(lambda z: inverse_measure(INIT_POSE, z), z) for z in zs]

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
            f'{text} (MODEL.md "Landmark initialisation"); inferred up to an overall sign, which no covariance shows',
        )

    problems = []
    kinds = set()
    for a in range(k):
        for b in range(a + 1, k):
            off = cov[2 * a : 2 * a + 2, 2 * b : 2 * b + 2]
            exact = L_p[a] @ setting.pose_cov @ L_p[b].T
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
    yield finding(
        "init_landmarks",
        "cross-covariance",
        problems,
        "covariances between landmarks are "
        + (chosen[kinds.pop()] if kinds in ({"zero"}, {"exact"}) else "each zero or exact"),
        'between landmarks i and j: zero (the course) or L_p,i P_pose L_p,j^T (MODEL.md "Landmark initialisation")',
    )
    yield from probes.covariance_findings(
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
