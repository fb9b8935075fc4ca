"""The filter's state checked after every step: divergence is an answer, not a number.

The checks after a step are O(n) for n = 3 + 2k states and never scan nor factorise P:
  - ``check_numbers``: x finite, every variance (P's diagonal) finite and > 0, the NIS finite
    (after every correction too);
  - ``check_blocks``: the 3x3 pose block and each landmark's 2x2 block positive definite (what
    NEES, Mahalanobis distances and ellipses need);
  - ``check_pose``, after a predict: what a predict changes (the pose's mean, variances, block).
Positive definiteness in the observed directions is checked by every update's own Cholesky of S
(``innovation_factor``, ``block_nis``). A full Cholesky of P costs O(n^3): ``check_factorisable``
does it once, after a run, where P is reported. An off-diagonal entry of a positive semi-definite
P is bounded by sqrt(P_ii P_jj), so finite variances keep P finite.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from slamviz.core.errors import DivergenceError
from slamviz.core.numerics import Matrix, Vector
from slamviz.core.steps import Innovation, PoseBelief, State, state_names

#: Double precision resolves about 16 significant digits (1 / eps = 4.5e15): variances further
#: apart than ``PRECISION`` cannot be told apart from rounding.
EPS = float(np.finfo(np.float64).eps)
PRECISION = 1e12
LOST = "the covariance lost positive definiteness"


def check_numbers(state: State, innovations: Iterable[Innovation] = (), nis: float = 0.0) -> None:
    """Raise ``DivergenceError`` (not yet located) unless x is finite, every variance finite and
    positive, and the NIS of ``innovations`` and the stacked ``nis`` finite."""
    _check_x(state)
    _check_variances(state, state.variances())
    for inn in innovations:
        if not math.isfinite(inn.nis):
            raise DivergenceError("the NIS is not finite", _innovation_overflow(inn))
    if not math.isfinite(nis):
        raise DivergenceError("the NIS is not finite", "the stacked innovation squares beyond double precision")


def check_blocks(state: State, pose: PoseBelief) -> None:
    """Raise ``DivergenceError`` (not yet located) unless the pose's 3x3 block and each
    landmark's 2x2 block are positive definite; the variances are known positive."""
    _check_pose_block(state, pose.cov.tolist())
    blocks = state.landmark_covariances()
    if len(blocks):
        # |correlation| < 1 with positive variances: the 2x2 block's test, safe from overflow.
        rho = blocks[:, 0, 1] / np.sqrt(blocks[:, 0, 0]) / np.sqrt(blocks[:, 1, 1])
        if not np.abs(rho).max() < 1:
            i = int(np.argmax(~(np.abs(rho) < 1)))
            detail = f"landmark {state.landmark_ids[i]}'s x-y correlation is {rho[i]:.6g}"
            raise DivergenceError(LOST, f"{detail}; {spread(state.variances())}")


def check_pose(state: State, pose: PoseBelief) -> None:
    """After a predict: the pose's mean, variances and 3x3 block sound. A predict changes nothing
    else (docs/model.md "Motion": the pose entries of x and the pose rows and columns of P), and
    reading x and P's diagonal again would cost a cache miss per state it never touched."""
    mean, cov = pose.mean.tolist(), pose.cov.tolist()  # plain floats test faster than numpy calls
    if not all(math.isfinite(v) for v in mean):
        i = next(i for i, v in enumerate(mean) if not math.isfinite(v))
        raise DivergenceError("the state is no longer finite", f"{_name(state, i)} = {mean[i]}: {_overflow(mean[i])}")
    if not all(0 < cov[i][i] < math.inf for i in range(3)):
        _check_variances(state, np.diagonal(pose.cov))
    _check_pose_block(state, cov)


def _check_x(state: State) -> None:
    x = state.x
    if not math.isfinite(x.sum()) and not np.isfinite(x).all():  # a finite sum has finite terms
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise DivergenceError("the state is no longer finite", f"{_name(state, i)} = {x[i]}: {_overflow(x[i])}")


def _check_variances(state: State, variances: Vector) -> None:
    """``variances``, the first len(variances) of the state's, finite and positive."""
    if not (variances.min() > 0 and variances.max() < np.inf):  # a NaN fails both
        i = int(np.flatnonzero(~((variances > 0) & (variances < np.inf)))[0])
        detail = f"the variance of {_name(state, i)} is {variances[i]:.3g}"
        if variances[i] <= 0:
            raise DivergenceError(LOST, f"{detail}; {spread(variances)}")
        raise DivergenceError("the covariance is no longer finite", f"{detail}: {_overflow(variances[i])}")


def _check_pose_block(state: State, cov: list[list[float]]) -> None:
    """The pose's 3x3 block ``cov``, its variances known positive, positive definite."""
    if not _correlations_valid(cov):
        variances = np.array([cov[i][i] for i in range(3)])
        raise DivergenceError(LOST, f"the pose's 3x3 block is not positive definite; {spread(variances)}")


def _correlations_valid(c: list[list[float]]) -> bool:
    """Whether the 3x3 covariance ``c`` with positive variances is positive definite: Sylvester's
    criterion on its correlation matrix (|r01| < 1, det > 0), safe from overflow."""
    s = [math.sqrt(c[i][i]) for i in range(3)]
    r01, r02, r12 = c[1][0] / s[0] / s[1], c[2][0] / s[0] / s[2], c[2][1] / s[1] / s[2]
    return abs(r01) < 1 and 1 - r01 * r01 - r02 * r02 - r12 * r12 + 2 * r01 * r02 * r12 > 0


def innovation_factor(
    S: Matrix, jacobians: tuple[Matrix, ...], z_hat: Matrix, ids: list[int], variances: Callable[[], Vector]
) -> Matrix:
    """L with S = L L^T (Cholesky), or a ``DivergenceError`` saying why S has none: a Jacobian
    (H_p, H_l) not finite at the predicted ``z_hat`` (m, 2), S not finite, or S not positive
    definite, its scale told by ``variances()`` (the noise's and P's, computed only then)."""
    which = f"landmark {ids[0]}" if len(ids) == 1 else f"landmarks {ids}"
    if not np.isfinite(z_hat).all():  # h(x) of a finite x is finite: an earlier correction broke x
        raise DivergenceError("the state is no longer finite", f"the prediction of {which}: {_overflow(np.nan)}")
    if not all(np.isfinite(H).all() for H in jacobians):
        bad = next(i for i in range(len(ids)) if not all(np.isfinite(H[i]).all() for H in jacobians))
        z = ", ".join(f"{v:.3g}" for v in z_hat[bad])
        raise DivergenceError(
            "the measurement Jacobian is not finite",
            f"landmark {ids[bad]} is predicted at z = ({z}), where the model's derivatives overflow",
        )
    if not np.isfinite(S).all():
        raise DivergenceError("the innovation covariance is not finite", f"S of {which}: {_overflow(np.inf)}")
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise DivergenceError(
            LOST, f"S of {which} has no Cholesky factor; {spread(variances())}"
        ) from None


def block_nis(S_blocks: Matrix, nu: Matrix, ids: list[int], variances: Callable[[], Vector]) -> Vector:
    """nu_i^T S_i^-1 nu_i for each landmark's own 2x2 block S_i (m, 2, 2) and innovation nu_i
    (m, 2); a ``DivergenceError`` when a block is singular to double precision (the whole S
    factorised, but only just), its scale told by ``variances()``."""
    try:
        return np.einsum("mi,mi->m", nu, np.linalg.solve(S_blocks, nu[..., None])[..., 0])
    except np.linalg.LinAlgError:
        which = f"landmark {ids[0]}" if len(ids) == 1 else f"one of landmarks {ids}"
        raise DivergenceError(LOST, f"S of {which} is singular to double precision; {spread(variances())}") from None


def check_factorisable(P: Matrix) -> None:
    """Raise ``DivergenceError`` (not yet located) unless the whole P has a Cholesky factor: O(n^3),
    so done once, by the commands that report P, not after every step."""
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        why = f"the whole P ({len(P)} x {len(P)}) has no Cholesky factor; {spread(np.diagonal(P))}"
        raise DivergenceError(LOST, why) from None


def spread(variances: Vector) -> str:
    """Why rounding broke P: the span of the positive ``variances``, against double precision."""
    positive = variances[(variances > 0) & (variances < np.inf)]
    if not len(positive):
        return "no variance is positive any more"
    small, large = float(positive.min()), float(positive.max())
    span = f"variances from {small:.3g} to {large:.3g} (a ratio of {large / small:.1e})"
    if large / small < PRECISION:
        return f"{span}: rounding errors accumulated over the run"
    return f"{span} are beyond what double precision resolves (16 digits; rounding at {large:.3g} is {large * EPS:.1g})"


def _name(state: State, i: int) -> str:
    return state_names(state.landmark_ids)[i]


def _overflow(value: float) -> str:
    if np.isnan(value):
        return "a computation overflowed double precision or divided zero by zero"
    return "the numbers overflowed double precision (about 1.8e308)"


def _innovation_overflow(inn: Innovation) -> str:
    nu = ", ".join(f"{v:.3g}" for v in inn.nu)
    sigma = ", ".join(f"{v:.3g}" for v in np.sqrt(np.diagonal(inn.S)))
    return f"landmark {inn.landmark}'s innovation ({nu}) against sigmas of ({sigma}) squares beyond double precision"
