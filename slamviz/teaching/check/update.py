"""update: H inferred at a tiny P_pre, then the gain and the covariance update with the student's own H (docs/model.md "Update")."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from slamviz.core.models.course import inverse_measure
from slamviz.core.numerics import Matrix, Vector, jacobian, wrap
from slamviz.teaching.check import probes
from slamviz.teaching.check.findings import Finding, call, finding
from slamviz.teaching.check.beyond import notes_beyond
from slamviz.teaching.student import StudentFilter

EPS = 1e-10  # P_pre = EPS I: S = Q (1 + O(1e-6)) with the course's Q
DELTA = 0.1  # measurement step of the H probes (the correction is affine in z)
GAIN_STEP = 1e-3  # measurement step of the gain probes at a full P_pre (central: sequential is exact to O(step^2))

UPDATE_POSE = np.array([0.5, -0.3, 0.4])
H_HINTS = {
    ("bearing", "pose"): "look at the pose part of your H row for the bearing: [dy/q, -dx/q, -1]",
    ("range", "pose"): "look at the pose part of your H row for the range: [-dx/sqrt(q), -dy/sqrt(q), 0]",
    ("bearing", "landmark"): "look at the landmark part of your H row for the bearing: [-dy/q, dx/q]",
    ("range", "landmark"): "look at the landmark part of your H row for the range: [dx/sqrt(q), dy/sqrt(q)]",
}

FUNCTION = "update"
#: The checks in the course's setting, in order (a grade's tests).
CHECKS = (
    "predicted measurement",
    "measurement Jacobian H",
    "bearing wrapping",
    "Kalman gain",
    "covariance update",
    "symmetric",
    "positive semi-definite",
)


HEADING_NEAR_PI = 3.0  # rad: the course's robot turns through +-pi, where atan2(dy, dx) - theta leaves [-pi, pi]


def _wrap_case(k: int) -> Vector:
    """A pose with landmarks just inside +pi and -pi of its heading, the others as ``landmark_rays``."""
    x = probes.state_of(np.array([0.5, -0.3, 0.3]), k)
    for j, (bearing, r) in enumerate(((np.pi - 0.01, 3.0), (-np.pi + 0.01, 4.0))):
        x[3 + 2 * j : 5 + 2 * j] = x[:2] + r * np.array([np.cos(x[2] + bearing), np.sin(x[2] + bearing)])
    return x


def checks(student: StudentFilter, setting: probes.Setting) -> Iterator[Finding]:
    k = setting.k
    x = probes.state_of(UPDATE_POSE, k)
    n = len(x)
    names = probes.names_of(k)
    z_names = [f"{kind} of landmark {j}" for j in range(k) for kind in ("bearing", "range")]
    Q_big = np.kron(np.eye(k), setting.Q)
    shapes = ((n, 1), (n, n))

    def correct(case: str, state: Vector, P: Matrix, z: Vector) -> tuple:
        X, P_out = call(student, "update", case, probes.column(state), P, probes.column(z), setting.Q, k, shapes=shapes)
        return X[:, 0], P_out

    tiny = EPS * np.eye(n)
    z0 = probes.measure_all(x, k) + np.tile([0.02, -0.05], k)
    case = f"k = {k}, P_pre = {EPS:g} I, the course's Q"
    X0, _ = correct(case, x, tiny, z0)
    M = np.column_stack(
        [
            probes.state_difference(
                correct(case, x, tiny, z0 + DELTA * e)[0], correct(case, x, tiny, z0 - DELTA * e)[0]
            )
            / (2 * DELTA * EPS)
            for e in np.eye(2 * k)
        ]
    )
    H = Q_big @ M.T
    z_model = probes.measure_all(x, k)
    H_model = _measurement_jacobian(x, k)
    nu = probes.measurement_difference(z0, z_model)
    c0 = probes.state_difference(X0, x) / EPS  # = H^T Q^-1 nu at P_pre = EPS I
    H_measured = _at_measurement(x, z0, k)
    ignores_z = not np.abs(M).max() > 1e-9 * np.abs(H_model.T @ np.linalg.inv(Q_big)).max()
    if ignores_z:  # no measurement moves the state: the innovation is zero whatever z is
        H = H_model  # the gain and covariance checks then judge the student's formulas with the model's H
        h_finding = Finding("update", "measurement Jacobian H", False, "cannot be inferred: your correction does not "
                            "depend on the measurement (see predicted measurement)", "fix z_hat first")
    elif _near(c0, H_measured.T @ np.linalg.solve(Q_big, nu)) and not _near(c0, H_model.T @ np.linalg.solve(Q_big, nu)):
        # At z0 the correction is H_measured^T Q^-1 nu; at zero innovation H_measured is the model's.
        M, H = H_measured.T @ np.linalg.inv(Q_big), H_model
        h_finding = finding(
            "update",
            "measurement Jacobian H",
            [
                "H is evaluated at the landmark position the measurement gives, not at the estimate in X_pre "
                f"(the correction at P_pre = {EPS:g} I with a nonzero innovation matches that H)"
            ],
            "",
            'H = dh/dX at X_pre: dx = l_x - x, dy = l_y - y from X_pre, never from measure (docs/model.md "Update")',
        )
    else:
        h_finding = _jacobian_finding(H, H_model, names, z_names)

    if ignores_z:
        z_hat = z_model
        problems = [
            f"your update leaves X_pre as it is for every measurement (dX/dz = 0 at P_pre = {EPS:g} I): the "
            "innovation z - z_hat is always zero: is z_hat taken from the measurement instead of from X_pre?"
        ]
        hint = 'z_hat = h(X_pre), the landmark estimates seen from the pose (docs/model.md "Measurement")'
    elif np.linalg.matrix_rank(M, tol=1e-6 * np.abs(M).max()) < 2 * k:
        z_hat = z_model
        problems = ["cannot be inferred: your correction does not tell the 2k measurement components apart (see H)"]
        hint = "fix H first"
    else:
        z_hat = z0 - np.linalg.lstsq(M, probes.state_difference(X0, x) / EPS, rcond=None)[0]
        offset = probes.measurement_difference(z_hat, z_model)
        wrong = np.flatnonzero(np.abs(offset) > 1e-5)
        shown = np.where(np.arange(2 * k) % 2 == 0, wrap(z_hat), z_hat)
        problems = [f"z_hat[{i}] ({z_names[i]}) is {shown[i]:+.4f}, expected {z_model[i]:+.4f}" for i in wrong]
        hint = (
            "beta_hat = wrap(atan2(dy, dx) - theta), r_hat = sqrt(dx^2 + dy^2), dx = l_x - x, dy = l_y - y "
            '(docs/model.md "Measurement")'
        )
        added = _added_noise(offset, setting)
        if problems and added:
            problems = [f"z_hat adds {added} to every predicted measurement: {problems[0]}"]
            hint = (
                "the predicted measurement is h(X_pre) alone; the noise enters through Q in S = H P_pre H^T + Q " + hint
            )
    yield finding(
        "update",
        "predicted measurement",
        problems,
        f"predicted measurements z_hat (inferred from the correction at P_pre = {EPS:g} I) match the model",
        hint,
    )
    yield h_finding  # after z_hat: a wrong z_hat is the cause a student fixes first

    P_full = probes.covariance(n)
    yield (_across_pi_finding if setting.bearings_near_pi else _heading_finding)(correct, P_full, k)

    case = "a full P_pre, measure = your own z_hat (zero innovation)"
    _, P_post = correct(case, x, P_full, z_hat)
    gain = np.column_stack(
        [
            probes.state_difference(
                correct(case, x, P_full, z_hat + GAIN_STEP * e)[0],
                correct(case, x, P_full, z_hat - GAIN_STEP * e)[0],
            )
            / (2 * GAIN_STEP)
            for e in np.eye(2 * k)
        ]
    )
    S = H @ P_full @ H.T + Q_big
    K = P_full @ H.T @ np.linalg.inv(S)
    problems = probes.entry_problems(
        "K", gain, K, lambda i, m: f"d({names[i]})/d({z_names[m]})", 1e-5 * np.abs(K).max(), 1e-4
    )
    if problems and ignores_z:
        problems = ["dX/dz is zero because the innovation is (see predicted measurement)"]
    elif problems and not np.abs(gain - _stale_gain(P_full, H, setting.Q, k)).max() > 1e-4 * np.abs(K).max():
        problems = [
            "each landmark's innovation is taken at X_pre: in a sequential update, landmark i's z_hat and "
            f"innovation come from the state the corrections of landmarks 0..i-1 left (stale estimates; {problems[0]})"
        ]
    yield finding(
        "update",
        "Kalman gain",
        problems,
        "Kalman gain K = P_pre H^T S^-1 (inferred as dX/dz, with your H) holds for a full P_pre",
        "X = X_pre + K nu, K = P_pre H^T S^-1, S = H P_pre H^T + Q (one Q per landmark); landmark by "
        'landmark, each innovation is taken at the state the previous update left (docs/model.md "Update")',
    )
    expected = P_full - K @ S @ K.T
    problems = probes.entry_problems("P", P_post, expected, probes.cov_names(names), 1e-5 * np.abs(P_full).max(), 1e-4)
    yield finding(
        "update",
        "covariance update",
        problems,
        "covariance update P = (I - K H) P_pre (with your H) holds for a full P_pre",
        "P = (I - K H) P_pre, K = P_pre H^T S^-1, S = H P_pre H^T + Q; "
        'landmark by landmark, each update starts from the P the previous one left (docs/model.md "Update")',
    )
    yield from probes.covariance_findings(
        "update", "P", P_post, names, "P = its transpose: P_pre - K S K^T is symmetric by construction"
    )


notes = notes_beyond(checks)


def _stale_gain(P: Matrix, H: Matrix, Q: Matrix, k: int) -> Matrix:
    """dX/dz at zero innovation of a sequential update whose every innovation is z_i - h_i(X_pre):
    landmark i's columns are its own gain K_i = P_(i-1) H_i^T S_i^-1, without the H_i dX/dz of the
    corrections before it that re-taking z_hat at the current state brings (docs/model.md "Update")."""
    gain, P = np.zeros((len(P), 2 * k)), P.copy()
    for i in range(k):
        H_i = H[2 * i : 2 * i + 2]
        S = H_i @ P @ H_i.T + Q
        K_i = P @ H_i.T @ np.linalg.inv(S)
        gain[:, 2 * i : 2 * i + 2] = K_i
        P = P - K_i @ S @ K_i.T
    return gain


def _measurement_jacobian(x: Vector, k: int) -> Matrix:
    """dh/dX of the stacked z_hat at ``x``, by finite differences (docs/model.md "Measurement")."""
    return jacobian(lambda s: probes.measure_all(s, k), x, probes.measurement_difference)


def _at_measurement(x: Vector, z: Vector, k: int) -> Matrix:
    """H with each landmark's rows taken where its measurement puts it (the landmark
    initialisation of docs/model.md applied to z), the mistake of linearising at the measurement."""
    H = np.zeros((2 * k, len(x)))
    for j in range(k):
        moved = x.copy()
        moved[3 + 2 * j : 5 + 2 * j] = inverse_measure(x[:3], z[2 * j : 2 * j + 2])
        H[2 * j : 2 * j + 2] = _measurement_jacobian(moved, k)[2 * j : 2 * j + 2]
    return H


def _near(a: Vector, b: Vector) -> bool:
    return bool(np.linalg.norm(a - b) <= 1e-4 * np.linalg.norm(b))


def _added_noise(offset: Vector, setting: probes.Setting) -> str:
    """What constant the student's z_hat adds to each (beta, r): measure_cov's variances or sigmas."""
    per_landmark = offset.reshape(-1, 2)
    for text, value in (
        ("measure_cov's variances (sigma_beta^2, sigma_r^2)", np.diag(setting.Q)),
        ("the sensor sigmas (sigma_beta, sigma_r)", np.sqrt(np.diag(setting.Q))),
    ):
        if np.allclose(per_landmark, value, rtol=1e-3, atol=1e-7):
            return text
    return ""


def _jacobian_finding(H: Matrix, expected: Matrix, names: list[str], z_names: list[str]) -> Finding:
    """The inferred H (2k x n) against finite differences of the stacked z_hat, entry by entry."""

    def entry(i: int, m: int) -> str:
        return f"d({z_names[i]})/d({names[m]})"

    problems = probes.entry_problems("H", H, expected, entry, 1e-5, 1e-4)
    hint = ""
    too_large = np.abs(H).max() / np.abs(expected).max()
    if too_large > 100:
        problems = [
            f"your correction at P_pre = {EPS:g} I is {too_large:.3g} times too large for the "
            "model's H (there dX/dz = P_pre H^T Q^-1): is measure_cov missing from S?"
        ]
        hint = 'S = H P_pre H^T + Q, one Q per landmark (docs/model.md "Update")'
    elif problems and not probes.entry_problems("H", -H, expected, entry, 1e-5, 1e-4):
        problems = [
            f"every entry of H has the wrong sign ({problems[0]}): is your innovation z_hat - z instead of z - z_hat?"
        ]
        hint = 'nu = z - z_hat, bearing wrapped; X = X_pre + K nu (docs/model.md "Update")'
    elif problems:
        i, m = np.argwhere(np.abs(H - expected) > 1e-5 + 1e-4 * np.abs(expected))[0]
        j, kind = i // 2, z_names[i].split()[0]
        part = "pose" if m < 3 else "landmark" if (m - 3) // 2 == j else None
        hint = (
            f'{H_HINTS[kind, part]}, with dx = l_x - x, dy = l_y - y, q = dx^2 + dy^2 (docs/model.md "Measurement")'
            if part
            else f"landmark {j}'s rows of H are zero outside the pose columns and its own columns {3 + 2 * j}, {4 + 2 * j}"
        )
    return finding(
        "update",
        "measurement Jacobian H",
        problems,
        f"measurement Jacobian H (inferred from the correction at P_pre = {EPS:g} I) matches finite differences",
        hint,
    )


def _heading_finding(correct: Callable[..., tuple], P: Matrix, k: int) -> Finding:
    """The course's setting: at a heading near pi, atan2(dy, dx) - theta is 2 pi off for the
    landmarks whose direction has wrapped; wrapping it, or the innovation, keeps the correction of
    a measurement equal to the prediction (bearings in [-pi, pi], as the sensor gives them) as small
    as the same measurement's seen at a heading where nothing wraps (docs/model.md "Measurement")."""
    moves = []
    for heading in (UPDATE_POSE[2], HEADING_NEAR_PI):
        x = probes.state_of(np.array([*UPDATE_POSE[:2], heading]), k)
        case = f"heading {heading:+.2f} rad, measure = the model's z_hat, a full P_pre"
        X, _ = correct(case, x, P, probes.measure_all(x, k))
        moves.append(np.linalg.norm(probes.state_difference(X, x)))
    rays = probes.landmark_rays(k)[:, 0]
    wrapped = [j for j in range(k) if abs(HEADING_NEAR_PI + rays[j]) > np.pi]
    problems = []
    if moves[1] > 10 * moves[0] + 1e-9:
        problems = [
            f"at a heading of {HEADING_NEAR_PI:+.2f} rad, a measurement equal to the model's prediction moved the "
            f"state by {moves[1]:.3g} (at {UPDATE_POSE[2]:+.2f} rad: {moves[0]:.3g}); the directions of landmarks "
            f"{', '.join(map(str, wrapped))} have wrapped there: neither the predicted bearing nor the innovation "
            "is wrapped"
        ]
    return finding(
        "update",
        "bearing wrapping",
        problems,
        f"bearings are wrapped (at a heading of {HEADING_NEAR_PI:+.2f} rad, a measurement equal to the prediction "
        "corrects nothing)",
        'wrap the predicted bearing, beta_hat = warp2pi(atan2(dy, dx) - theta) (docs/model.md "Measurement"), '
        "or the bearing innovations, nu[0::2] = warp2pi(nu[0::2])",
    )


def _across_pi_finding(correct: Callable[..., tuple], P: Matrix, k: int) -> Finding:
    """Beyond the course (bearings near +-pi): bearing innovations are wrapped (docs/model.md "Update"):
    stepping a measured bearing across +-pi must change the correction as much as the same step
    away from it (the update is affine in z)."""
    x = _wrap_case(k)
    z_model = probes.measure_all(x, k)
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
        away, across = probes.state_difference(results[1], results[0]), probes.state_difference(results[2], results[1])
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
    return finding(
        "update",
        "bearing wrapping",
        problems,
        "bearing innovations are wrapped (a measurement across +-pi from the prediction corrects a little)",
        'wrap the bearing of every innovation: nu[0::2] = warp2pi(nu[0::2]) (docs/model.md "Update")',
    )
