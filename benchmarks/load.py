"""slamviz under load: three workloads idle on one BLAS thread, idle by default, and beside busy processes.

  course eval  ``slamviz eval data/data.txt`` as a user runs it (the whole process)
  step         one predict and one update observing 20 of 1000 landmarks, all correlated
               (``benchmarks/engine.py``'s step, in this process)
  jcbb world   ``slamviz eval WORLD --json`` with default flags on ``simulate grid`` (200 landmarks,
               ids hidden, 2 clutter returns per scan, detection 0.9, a 10 m / 180 degree sensor,
               300 steps, odometry sigmas 0.1 m, 0.05 m, 0.03 rad); also its precision, recall
               and map size against the true landmarks

Three machine states, each figure a median: "1 thread" (OPENBLAS_NUM_THREADS=1, idle: the
reference), "default" (idle, slamviz's own thread choice) and "load N" (the default beside N
busy processes, ``busy.py``).

Goals: each workload under a load of 2 within 1.5x of its 1-thread idle figure; the jcbb world
idle under 15 s with precision >= 0.995, recall >= 0.98, the map within 5% of the true count.

    python benchmarks/load.py [--load 2] [--runs 5] [--json]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from busy import benchmark_parser, busy, single_threaded
from engine import observation, timed, world

from slamviz.core.records import Control

ROOT = Path(__file__).resolve().parents[1]
COURSE = ROOT / "data" / "data.txt"
WORLD = ["grid", "--landmarks", "200", "--steps", "300", "--range", "10", "--fov", "180", "--detection-prob", "0.9",
         "--clutter", "2", "--hide-ids", "--sim-sigma-x", "0.1", "--sim-sigma-y", "0.05", "--sim-sigma-alpha", "0.03"]
GOALS = {"load_ratio": 1.5, "jcbb_s": 15.0, "precision": 0.995, "recall": 0.98, "map_error": 0.05}


def command(args: list[str], runs: int, one_thread: bool) -> tuple[float, str]:
    """The median seconds of ``python -m slamviz ARGS`` and its last standard output."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "slamviz", *args], env=env, capture_output=True, text=True, check=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times), done.stdout


def step_seconds(repeats: int) -> float:
    """The median seconds of one 1000-landmark step (engine.py's), in this process's state."""
    engine, landmarks = world(1000, "batch")
    m = observation(engine, landmarks, 20, np.random.default_rng(1000))
    control = Control(1.0, 0.05, 2)

    def step():
        engine.predict(control)
        engine.update(m)

    return timed(step, repeats, at_least=2.0)


def state(world_file: str, runs: int, one_thread: bool) -> dict[str, float]:
    """The three workloads' figures in the machine's present state."""
    course_s, _ = command(["eval", str(COURSE)], runs, one_thread)
    jcbb_s, out = command(["eval", world_file, "--json"], max(1, runs // 2), one_thread)
    if one_thread:
        with single_threaded():
            step_s = step_seconds(30)
    else:
        step_s = step_seconds(30)
    association = json.loads(out)["association"]
    seen = association["true_landmarks_seen"]
    return {
        "course_eval_s": course_s, "step_ms": 1e3 * step_s, "jcbb_s": jcbb_s,
        "precision": association["precision"], "recall": association["recall"],
        "map_landmarks": association["map_landmarks"], "true_landmarks": 200, "true_landmarks_seen": seen,
        "map_error": abs(association["map_landmarks"] - 200) / 200,
    }


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--runs", type=int, default=5, help="runs of each command (default 5; the jcbb world half)")
    parser.add_argument("--steps", type=int, default=300, help="the jcbb world's steps (default 300)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        world_file = str(Path(folder) / "grid.txt")
        spec = [*WORLD[: WORLD.index("--steps") + 1], str(args.steps), *WORLD[WORLD.index("--steps") + 2 :]]
        subprocess.run([sys.executable, "-m", "slamviz", "simulate", *spec, "-o", world_file], check=True,
                       capture_output=True)
        states = {"1 thread": state(world_file, args.runs, True), "default": state(world_file, args.runs, False)}
        if args.load:
            with busy(args.load):
                states[f"load {args.load}"] = state(world_file, args.runs, False)
    reference = states["1 thread"]
    loaded = states.get(f"load {args.load}")
    ratios = {key: loaded[key] / reference[key] for key in ("course_eval_s", "step_ms", "jcbb_s")} if loaded else {}
    result = {"states": states, "load_over_one_thread": ratios, "goals": GOALS}
    if args.json:
        print(json.dumps(result))
        return
    names = {"course_eval_s": "course eval, s", "step_ms": "1000-landmark step, ms", "jcbb_s": "jcbb world, s"}
    print(f"{'':24}" + "".join(f"{name:>12}" for name in states) + (f"{'load/1 thread':>15}" if ratios else ""))
    for key, name in names.items():
        line = f"{name:24}" + "".join(f"{s[key]:>12.3f}" for s in states.values())
        print(line + (f"{ratios[key]:>15.2f}" if ratios else ""))
    d = states["default"]
    print(f"\njcbb world, default flags, idle: {d['jcbb_s']:.1f} s (goal < 15), precision {d['precision']:.4f} (>= 0.995), "
          f"recall {d['recall']:.4f} (>= 0.98), map {d['map_landmarks']} for 200 true landmarks "
          f"({100 * d['map_error']:.1f}% off, goal at most 5%)")
    if ratios:
        print(f"under a load of {args.load}, each within {GOALS['load_ratio']}x of its 1-thread idle figure: "
              + ", ".join(f"{names[k].split(',')[0]} {v:.2f}x" for k, v in ratios.items()))


if __name__ == "__main__":
    main()
