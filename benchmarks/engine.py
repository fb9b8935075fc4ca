"""Engine speed at scale: slamviz's in-place block EKF against the dense textbook one and the floor.

For each map size, a random world with k landmarks, all in the state with full correlations;
one step = one predict and one update observing 20 landmarks. Figures per step, means over at
least half a second:
  slamviz  the engine (predict O(k) on the pose rows/columns; update: P H^T from the observed
           columns, Cholesky of S, in-place rank-2m syrk downdate)
  dense    the textbook formulas on full matrices: G P G^T with a full G, a full H, inv(S), (I - K H) P
  floor    the bare in-place rank-2m syrk on a P of that size, which any exact update must do
The dense baseline is checked to give the same x and P as slamviz (1e-9 relative) before it is
timed. Peak memory is what Python's tracemalloc sees during slamviz's steps (P included).
Every figure is slamviz's default configuration (BLAS threads chosen by the work, core.threads),
but "1 thread" (BLAS on one thread, as OPENBLAS_NUM_THREADS=1 gives it, idle) and "load N"
(the default with N busy processes beside it); the floor's syrk runs on the threads slamviz
would give it.

Goals: at 1000 landmarks slamviz within 1.5x of the floor (idle), and under a load of 2 within
1.5x of its 1-thread idle figure.

    python benchmarks/engine.py [--sizes 10,100,500,1000,2000] [--observed 20] [--load 2] [--json]
"""

from __future__ import annotations

import json
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from busy import benchmark_parser, busy, single_threaded
from scipy.linalg.blas import dsyrk

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from dense_ekf import dense_predict, dense_update  # noqa: E402  (the tests' textbook EKF, one copy)

from slamviz.core import threads
from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.models.course import measure
from slamviz.core.records import Control, measurement


def world(k: int, mode: str, seed: int = 1) -> tuple[EkfSlam, np.ndarray]:
    """An engine with k landmarks, initialised with exact cross terms (a dense P)."""
    rng = np.random.default_rng(seed)
    landmarks = rng.uniform(-50, 50, (k, 2))
    engine = EkfSlam(FilterConfig(init_cross_cov="exact", update=mode))
    engine.initialise(measurement(tuple(range(k)), [measure(engine.x[:3], l) for l in landmarks], 1))
    return engine, landmarks


def observation(engine: EkfSlam, landmarks: np.ndarray, observed: int, rng: np.random.Generator):
    ids = tuple(int(j) for j in rng.choice(len(landmarks), size=min(observed, len(landmarks)), replace=False))
    z = [measure(engine.x[:3], landmarks[j]) + rng.normal(scale=[0.01, 0.08]) for j in ids]
    return measurement(ids, z, 2)


def dense_step(x, P, control: Control, m, R, Q, slots):
    """Predict and update with full matrices, as textbooks write them (tests/dense_ekf.py)."""
    x, P = dense_predict(x, P, control.d, control.alpha, R)
    return dense_update(x, P, slots, m.z, Q)


def timed(fn, repeats: int, at_least: float = 0.5) -> float:
    """The mean seconds of ``fn`` over ``repeats`` calls, or more until ``at_least`` seconds have
    passed: a mean over a long window is what a run takes on a shared machine (a median of short
    calls hides the time slices the other processes take)."""
    fn()  # warm up: first calls pay for imports and allocations
    calls, start = 0, time.perf_counter()
    while calls < repeats or time.perf_counter() - start < at_least:
        fn()
        calls += 1
    return (time.perf_counter() - start) / calls


def row(k: int, observed: int, mode: str, repeats: int, load: int) -> dict[str, float | int | str]:
    threads.settle("scipy")  # the floor's syrk on the threads slamviz gives its own
    rng = np.random.default_rng(k)
    engine, landmarks = world(k, mode)
    control = Control(1.0, 0.05, 2)
    m = observation(engine, landmarks, observed, rng)
    # Check the dense baseline against slamviz on one step.
    x0, P0 = engine.x.copy(), engine.P.copy()
    slots = [engine.slot(j) for j in m.landmark_ids]
    engine.predict(control)
    engine.update(m)
    if mode == "batch":
        x_dense, P_dense = dense_step(x0, P0, control, m, engine.config.sigmas.R, engine.config.sigmas.Q, slots)
        scale = np.abs(P_dense).max()
        assert np.abs(engine.P - P_dense).max() <= 1e-9 * scale, "dense baseline disagrees with slamviz"
        assert np.abs(engine.x - x_dense).max() <= 1e-9 * max(1.0, np.abs(x_dense).max())
    n = len(engine.x)

    def slamviz_step():
        engine.predict(control)
        engine.update(m)

    tracemalloc.start()
    slamviz_step()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    slamviz_s = timed(slamviz_step, repeats)
    with single_threaded():
        one_thread_s = timed(slamviz_step, repeats)
    loaded_s = float("nan")
    if load:
        with busy(load):
            loaded_s = timed(slamviz_step, repeats)
    dense_s = timed(lambda: dense_step(x0, P0, control, m, engine.config.sigmas.R, engine.config.sigmas.Q, slots),
                    max(1, repeats // 10) if n > 1500 else max(2, repeats // 3), at_least=0) if mode == "batch" else float("nan")
    P_floor = np.asfortranarray(P0)
    W = np.asfortranarray(np.random.default_rng(0).normal(size=(n, 2 * len(slots))) * 1e-3)

    def floor():
        with threads.for_rows(n):
            dsyrk(-1.0, W, beta=1.0, c=P_floor, overwrite_c=True, trans=0, lower=0)

    floor_s = timed(floor, repeats)
    return {
        "landmarks": k, "observed": len(slots), "mode": mode,
        "slamviz_ms": 1e3 * slamviz_s, "one_thread_ms": 1e3 * one_thread_s, "load_ms": 1e3 * loaded_s,
        "dense_ms": 1e3 * dense_s, "floor_ms": 1e3 * floor_s,
        "peak_mib": (peak + P0.nbytes) / 2**20, "p_mib": P0.nbytes / 2**20,
    }


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--sizes", default="10,100,500,1000,2000", help="landmark counts (comma separated)")
    parser.add_argument("--observed", type=int, default=20, help="landmarks observed per update (default 20)")
    parser.add_argument("--repeats", type=int, default=30, help="timed repetitions per figure (default 30)")
    args = parser.parse_args()
    rows = []
    for k in (int(s) for s in args.sizes.split(",")):
        for mode in ("batch", "sequential"):
            rows.append(row(k, args.observed, mode, args.repeats, args.load))
    if args.json:
        print(json.dumps({"rows": rows, "load": args.load, "parallel_from_rows": threads.PARALLEL_FROM}))
        return
    print(f"BLAS: one thread below {threads.PARALLEL_FROM} rows of P, every core from there (core.threads)")
    print(f"{'landmarks':>9} {'mode':>10} {'slamviz ms':>10} {'1 thread':>9} {f'load {args.load}':>8} "
          f"{'/1 thread':>9} {'floor ms':>9} {'/floor':>7} {'dense ms':>10} {'dense/':>7} {'peak MiB':>9} {'P MiB':>7}")
    for r in rows:
        print(f"{r['landmarks']:>9} {r['mode']:>10} {r['slamviz_ms']:>10.3f} {r['one_thread_ms']:>9.3f} "
              f"{r['load_ms']:>8.3f} {r['load_ms'] / r['one_thread_ms']:>9.2f} {r['floor_ms']:>9.3f} "
              f"{r['slamviz_ms'] / r['floor_ms']:>7.2f} {r['dense_ms']:>10.1f} {r['dense_ms'] / r['slamviz_ms']:>7.1f} "
              f"{r['peak_mib']:>9.1f} {r['p_mib']:>7.1f}")


if __name__ == "__main__":
    main()
