"""Joint Compatibility Branch and Bound (Neira & Tardos, IEEE T-RA 17(6), 2001; ALGORITHMS.md).

A hypothesis pairs some returns with distinct landmarks. It is jointly compatible when the stacked
innovation nu_H, with its full covariance C_H = H_H P H_H^T + R_H (the cross terms H_j P H_l^T that
nearest neighbour ignores), passes D^2_H = nu_H^T C_H^-1 nu_H < chi2_2k(gate). The search keeps
C_H's Cholesky factor L and w = L^-1 nu_H along its path; adding (i, j) with c = H_H P H_j^T:

    y = L^-1 c,  Sigma = C_ij - y^T y,  r = nu_ij - y^T w,  D^2 += r^T Sigma^-1 r

(the incremental form, no inverse). The factor grows in place: at depth k the search holds
Y = L^-1 H_H P H_c^T for every candidate landmark c at once (2k rows, one block row more per
pairing), and each candidate's running y^T y and y^T w, so testing a pair is O(1) (a 2x2
Cholesky in closed form) and descending a level O(k c). No library call per node: on a busy
machine each BLAS call cost more than the whole test. The best hypothesis has the most pairings,
then the smallest D^2_H; a branch is cut when it cannot reach as many pairings as the best.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from math import sqrt

import numpy as np

from slamviz.core.association.nn import UNPAIRED
from slamviz.core.numerics import Matrix


class BudgetSpent(Exception):
    """The search visited its node budget."""


@dataclass(frozen=True, eq=False)
class Search:
    """JCBB's answer: pairing (m,) of landmark columns (``UNPAIRED`` for none), its joint D^2, the
    nodes visited, and whether the budget ran out (the pairing is then None)."""

    pairing: np.ndarray | None
    joint_d2: float
    nodes: int
    budget_spent: bool


def joint_gates(gate: float, m: int) -> np.ndarray:
    """chi2_2k(gate) for k = 1..m: entry k - 1 tests a hypothesis of k pairings. scipy's inverse
    upper tail, all at once (``core.stats``' bisection is O(dof) a step: 27 s at 1,100 returns);
    imported here, as JCBB needs it, not at start-up."""
    from scipy.special import chdtri

    return chdtri(2.0 * np.arange(1, m + 1), 1.0 - gate)


def jcbb(
    D2: Matrix, nu: Matrix, Q: Matrix, columns: np.ndarray, HPH: Matrix, gate: float, threshold: float, budget: int
) -> Search:
    """The pairing with most pairings (then least D^2_H) among the hypotheses JCBB builds: every
    pair individually compatible and every prefix, in return order, jointly compatible (a set
    whose prefixes fail a tighter early test is not reached, as in Neira and Tardos's search).

    Parameters
    ----------
    D2, nu : (m, n), (m, n, 2)
        Each return's squared distance and innovation to each landmark (``gating.distances``).
    Q : (m, 2, 2)
        Each return's sensor noise.
    columns, HPH : (c,), (2c, 2c)
        The landmark columns that are candidates of some return, and H_c P H_c^T for them
        stacked in that order (the joint covariance before sensor noise).
    gate, threshold : float
        The joint test's probability, and the individual gate chi2_2(gate) every pair must pass.
    budget : int
        Nodes the search may visit.
    """
    m, c = len(D2), len(columns)
    where = {int(col): k for k, col in enumerate(columns)}
    candidates = [sorted(map(int, np.flatnonzero(D2[i] < threshold)), key=lambda j, i=i: D2[i, j]) for i in range(m)]
    remaining = np.cumsum([bool(found) for found in candidates][::-1])[::-1].tolist() + [0]  # returns from i on that can pair
    tests = joint_gates(gate, m)
    deepest = min(m, c)
    Y = np.zeros((2 * deepest, 2 * c))  # rows 2k, 2k + 1: depth k's block row of L^-1 H_H P H_c^T
    yty = np.zeros((deepest + 1, c, 2, 2))  # at depth k, each candidate's y^T y
    ytw = np.zeros((deepest + 1, c, 2))  # and its y^T w
    own = HPH.reshape(c, 2, c, 2)[np.arange(c), :, np.arange(c), :]  # (c, 2, 2): H_j P H_j^T
    best: list = [(), np.inf]  # pairs, joint D^2
    nodes = 0

    def test(k: int, i: int, b: int, d2: float) -> tuple[float, ...] | None:
        """(l11, l21, l22, u1, u2, D^2) of the path at depth k plus (i, candidate b): Sigma's
        Cholesky factor [[l11, 0], [l21, l22]], u = its inverse times r, and the new joint D^2;
        None when Sigma is not positive definite or the joint test fails."""
        (a, off), (off2, d) = (own[b] + Q[i] - yty[k, b]).tolist()
        r1, r2 = (nu[i, columns[b]] - ytw[k, b]).tolist()
        if not a > 0:
            return None
        l11 = sqrt(a)
        l21 = 0.5 * (off + off2) / l11
        if not d - l21 * l21 > 0:
            return None
        l22 = sqrt(d - l21 * l21)
        u1 = r1 / l11
        u2 = (r2 - l21 * u1) / l22
        d2_new = d2 + u1 * u1 + u2 * u2
        return (l11, l21, l22, u1, u2, d2_new) if d2_new < tests[k] else None

    def descend(k: int, b: int, l11: float, l21: float, l22: float, u1: float, u2: float) -> None:
        """Depth k + 1's block row of Y (L_s^-1 (H_b P H_c^T - y_b^T Y)) and running sums."""
        p = 2 * b
        R = HPH[p : p + 2] - Y[: 2 * k, p : p + 2].T @ Y[: 2 * k]
        R[0] /= l11
        R[1] = (R[1] - l21 * R[0]) / l22
        Y[2 * k : 2 * k + 2] = R
        blocks = R.reshape(2, c, 2)
        np.add(yty[k], np.einsum("aci,acj->cij", blocks, blocks), out=yty[k + 1])
        np.add(ytw[k], u1 * blocks[0] + u2 * blocks[1], out=ytw[k + 1])

    def search(i: int, pairs: tuple, d2: float) -> Iterator[tuple[int, tuple, float]]:
        """The node (i, pairs, d2): yields each child node to search, in order (``explore`` runs
        them depth first, so depth k's rows of Y stay the path's while a child's subtree runs)."""
        nonlocal nodes
        nodes += 1
        if nodes > budget:
            raise BudgetSpent
        if i == m:
            if len(pairs) > len(best[0]) or (len(pairs) == len(best[0]) and d2 < best[1]):
                best[:] = [pairs, d2]
            return
        if len(pairs) + remaining[i] < len(best[0]):
            return  # cannot even tie the best
        k, used = len(pairs), {l for _, l in pairs}
        for j in candidates[i]:
            if j not in used and (passed := test(k, i, where[j], d2)) is not None:
                descend(k, where[j], *passed[:5])
                yield i + 1, (*pairs, (i, j)), passed[5]
        if len(pairs) + remaining[i + 1] >= len(best[0]):
            yield i + 1, pairs, d2  # return i left unpaired

    def explore() -> None:
        """The search depth first on a stack of its own: a scan of thousands of returns is as
        deep, past Python's recursion limit."""
        stack = [search(0, (), 0.0)]
        while stack:
            child = next(stack[-1], None)
            if child is None:
                stack.pop()
            else:
                stack.append(search(*child))

    try:
        explore()
    except BudgetSpent:
        return Search(None, float("nan"), budget, True)
    pairing = np.full(m, UNPAIRED)
    for i, j in best[0]:
        pairing[i] = j
    return Search(pairing, float(best[1]), nodes, False)
