"""Joint Compatibility Branch and Bound (Neira & Tardos, IEEE T-RA 17(6), 2001; ALGORITHMS.md).

A hypothesis pairs some returns with distinct landmarks. It is jointly compatible when the stacked
innovation nu_H, with its full covariance C_H = H_H P H_H^T + R_H (the cross terms H_j P H_l^T that
nearest neighbour ignores), passes D^2_H = nu_H^T C_H^-1 nu_H < chi2_2k(gate). The search keeps
C_H's Cholesky factor L and w = L^-1 nu_H along its path; adding (i, j) with c = H_H P H_j^T:

    y = L^-1 c,  Sigma = C_ij - y^T y,  r = nu_ij - y^T w,  D^2 += r^T Sigma^-1 r

(the incremental form: O(k^2) per node, no inverse). The best hypothesis has the most pairings,
then the smallest D^2_H; a branch is cut when it cannot reach as many pairings as the best.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.association.gating import chi2_gate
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
    """chi2_2k(gate) for k = 1..m: entry k - 1 tests a hypothesis of k pairings."""
    return np.array([chi2_gate(gate, 2 * k) for k in range(1, m + 1)])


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
    from scipy.linalg import solve_triangular  # here, not at import: play's start-up does not pay for it

    m = len(D2)
    where = {int(c): k for k, c in enumerate(columns)}
    candidates = [sorted(map(int, np.flatnonzero(D2[i] < threshold)), key=lambda j, i=i: D2[i, j]) for i in range(m)]
    remaining = np.cumsum([bool(c) for c in candidates][::-1])[::-1].tolist() + [0]  # returns from i on that can pair
    tests = joint_gates(gate, m)
    best: list = [(), np.inf]  # pairs, joint D^2
    nodes = 0

    def extend(pairs, L, w, d2, i, j):
        """(L, w, D^2) of ``pairs`` + (i, j), or None if it is not jointly compatible."""
        p = 2 * where[j]
        C_ij = HPH[p : p + 2, p : p + 2] + Q[i]
        r = nu[i, j]
        if pairs:
            rows = np.array([2 * where[l] + a for _, l in pairs for a in (0, 1)])
            y = solve_triangular(L, HPH[rows, p : p + 2], lower=True, check_finite=False)
            C_ij = C_ij - y.T @ y
            r = r - y.T @ w
        try:
            L_s = np.linalg.cholesky(0.5 * (C_ij + C_ij.T))
        except np.linalg.LinAlgError:
            return None
        u = solve_triangular(L_s, r, lower=True, check_finite=False)
        d2_new = d2 + float(u @ u)
        if not d2_new < tests[len(pairs)]:
            return None
        k = len(w)
        L_new = np.zeros((k + 2, k + 2))
        L_new[:k, :k] = L
        if pairs:
            L_new[k:, :k] = y.T
        L_new[k:, k:] = L_s
        return L_new, np.concatenate([w, u]), d2_new

    def search(i, pairs, L, w, d2):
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
        used = {l for _, l in pairs}
        for j in candidates[i]:
            if j not in used and (extended := extend(pairs, L, w, d2, i, j)) is not None:
                search(i + 1, (*pairs, (i, j)), *extended)
        if len(pairs) + remaining[i + 1] >= len(best[0]):
            search(i + 1, pairs, L, w, d2)  # return i left unpaired

    try:
        search(0, (), np.zeros((0, 0)), np.zeros(0), 0.0)
    except BudgetSpent:
        return Search(None, float("nan"), budget, True)
    pairing = np.full(m, UNPAIRED)
    for i, j in best[0]:
        pairing[i] = j
    return Search(pairing, float(best[1]), nodes, False)
