"""Where BLAS threads pay: a correction's kernels on one thread against every core, idle and under load.

A correction observing m landmarks on a P of n rows does a triangular solve W^T = L^-1 H P (trsm,
2m x n) and the in-place syrk downdate P -= W W^T (rank 2m). For each n, the median time of the
two with BLAS on one thread and on every core (threadpoolctl), and the same with ``--load N``
busy processes beside it. The crossover is the smallest n from which every core is faster by at
least 10% in both machine states: slamviz's ``core.threads.PARALLEL_FROM`` comes from it.

    python benchmarks/threads.py [--sizes 200,500,...] [--observed 20] [--load 2] [--json]
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np
from busy import benchmark_parser, busy
from scipy.linalg import blas
from threadpoolctl import threadpool_limits

from slamviz.core.threads import PARALLEL_FROM, cores

GAIN = 0.9  # every core must take at most this share of one thread's time


def kernels(n: int, observed: int, repeats: int) -> float:
    """Median seconds of one trsm + syrk pair on a P of n rows, rank 2 * observed."""
    rng = np.random.default_rng(n)
    k = 2 * observed
    P = np.asfortranarray(np.eye(n))
    HP = rng.normal(size=(k, n))
    A = rng.normal(size=(k, k))
    L = np.linalg.cholesky(A @ A.T + k * np.eye(k))
    times = []
    for _ in range(repeats + 1):
        B = HP.copy()
        start = time.perf_counter()
        W_t = blas.dtrsm(1.0, L, B.T, side=1, lower=1, trans_a=1, overwrite_b=1).T
        blas.dsyrk(-1e-9, W_t.T, beta=1.0, c=P, overwrite_c=True, trans=0, lower=0)
        times.append(time.perf_counter() - start)
    return statistics.median(times[1:])


def table(sizes: list[int], observed: int, repeats: int) -> list[dict[str, float]]:
    rows = []
    for n in sizes:
        row = {"rows": n}
        for threads in (1, cores()):
            with threadpool_limits(limits=threads, user_api="blas"):
                row[f"ms_{threads}"] = 1e3 * kernels(n, observed, repeats if n < 4000 else max(3, repeats // 4))
        rows.append(row)
    return rows


def crossover(states: dict[str, list[dict[str, float]]]) -> int | None:
    """The smallest n from which every core gains in every machine state (None: nowhere)."""
    many = f"ms_{cores()}"
    sizes = [r["rows"] for r in next(iter(states.values()))]
    for i, n in enumerate(sizes):
        if all(r[many] <= GAIN * r["ms_1"] for rows in states.values() for r in rows[i:]):
            return n
    return None


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--sizes", default="200,500,1000,2000,3000,4000,6000,8000", help="rows of P (comma separated)")
    parser.add_argument("--observed", type=int, default=20, help="landmarks per correction (default 20)")
    parser.add_argument("--repeats", type=int, default=20, help="timed repetitions (default 20)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    states = {"idle": table(sizes, args.observed, args.repeats)}
    if args.load:
        with busy(args.load):
            states[f"load {args.load}"] = table(sizes, args.observed, args.repeats)
    result = {"cores": cores(), "observed": args.observed, "states": states, "crossover_rows": crossover(states),
              "parallel_from": PARALLEL_FROM}
    if args.json:
        print(json.dumps(result))
        return
    many = f"ms_{cores()}"
    print(f"trsm + syrk of a correction observing {args.observed} landmarks, ms (median), {cores()} cores")
    print(f"{'rows of P':>10}" + "".join(f"{name + ', 1 thread':>18}{name + f', {cores()} threads':>19}" for name in states))
    for i, n in enumerate(sizes):
        print(f"{n:>10}" + "".join(f"{rows[i]['ms_1']:>18.3f}{rows[i][many]:>19.3f}" for rows in states.values()))
    print(f"every core gains >= {100 * (1 - GAIN):.0f}% in every state from {result['crossover_rows']} rows on "
          f"(slamviz: PARALLEL_FROM = {PARALLEL_FROM})")


if __name__ == "__main__":
    main()
