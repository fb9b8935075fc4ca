"""Chi-square quantiles for the consistency bands of NEES and NIS (integer degrees of freedom).

Closed forms of the chi-square CDF F(x; n) = P(n/2, x/2) for integer n, inverted by bisection:
    even n:  F = 1 - exp(-x/2) sum_{i<n/2} (x/2)^i / i!
    odd n:   F = erf(sqrt(x/2)) - exp(-x/2) sum_{i<(n-1)/2} (x/2)^(i+1/2) / Gamma(i+3/2)
Written here rather than imported from scipy.special because importing scipy costs `play`
0.1-0.2 s of start-up, its whole budget; tests check these against scipy.
"""

from __future__ import annotations

import math
import sys
from functools import lru_cache


def chi2_cdf(x: float, dof: int) -> float:
    """P(X <= x) for X ~ chi-square with integer ``dof`` >= 1 (terms summed in log space)."""
    if dof < 1:
        raise ValueError("dof must be a positive integer")
    if x <= 0:
        return 0.0
    h = x / 2
    if dof % 2 == 0:
        head, first_power, count = 1.0, 0.0, dof // 2
    else:
        head, first_power, count = math.erf(math.sqrt(h)), 0.5, (dof - 1) // 2
    tail = sum(
        math.exp(-h + (i + first_power) * math.log(h) - math.lgamma(i + first_power + 1))
        for i in range(count)
    )
    return min(1.0, max(0.0, head - tail))


def chi2_log_survival(x: float, dof: int) -> float:
    """ln P(X > x) for X ~ chi-square with integer ``dof`` >= 1, without underflow however far in
    the tail: 1 - F of the closed forms above, summed in log space,
        even n:  exp(-x/2) sum_{i<n/2} (x/2)^i / i!
        odd n:   erfc(sqrt(x/2)) + exp(-x/2) sum_{i<(n-1)/2} (x/2)^(i+1/2) / Gamma(i+3/2)
    (ln erfc(z) from its asymptotic series once erfc leaves the normal floats, z > 26.5: a
    subnormal erfc keeps too few bits)."""
    if dof < 1:
        raise ValueError("dof must be a positive integer")
    if not x > 0:  # 0, a negative x, or NaN (then NaN)
        return 0.0 if x <= 0 else math.nan
    if math.isinf(x):
        return -math.inf
    h = x / 2
    if h == 0:  # x/2 underflows (x subnormal): P(X > x) is 1 to double precision
        return 0.0
    first_power, count = (0.0, dof // 2) if dof % 2 == 0 else (0.5, (dof - 1) // 2)
    logs = [-h + (i + first_power) * math.log(h) - math.lgamma(i + first_power + 1) for i in range(count)]
    if dof % 2:
        z = math.sqrt(h)
        tail = math.erfc(z)
        asymptotic = -h - math.log(z * math.sqrt(math.pi)) + math.log1p(-0.5 / h + 0.75 / h**2)
        logs.append(math.log(tail) if tail >= sys.float_info.min else asymptotic)
    top = max(logs)
    return min(0.0, top + math.log(sum(math.exp(v - top) for v in logs)))


def chi2_quantile(p: float, dof: int) -> float:
    """The x with chi2_cdf(x, dof) = p, 0 < p < 1, by bisection to double precision."""
    if not 0 < p < 1:
        raise ValueError("p must lie in (0, 1)")
    low, high = 0.0, dof + 10.0 * math.sqrt(2.0 * dof) + 50.0
    while chi2_cdf(high, dof) < p:
        high *= 2
    for _ in range(200):
        mid = 0.5 * (low + high)
        if chi2_cdf(mid, dof) < p:
            low = mid
        else:
            high = mid
        if high - low <= 1e-13 * high:
            break
    return 0.5 * (low + high)


@lru_cache(maxsize=1024)
def band(dof: int, runs: int = 1, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided ``probability`` band of the average of ``runs`` chi-square(dof) values:
    [F^-1((1-p)/2; runs dof), F^-1((1+p)/2; runs dof)] / runs."""
    tail = (1 - probability) / 2
    total = dof * runs
    return chi2_quantile(tail, total) / runs, chi2_quantile(1 - tail, total) / runs
