"""Data association without ids: nearest neighbour against JCBB where gates overlap.

The world (``simulate grid``): 200 landmarks on a 2.5 m grid, each moved by up to 0.25 m (so
neighbours are 2 to 3 m apart); a wandering path of 500 steps; a sensor of 10 m range and 180
degrees that detects each landmark in view with probability 0.9 and adds Poisson(2) clutter
returns per scan; ids hidden. The filter's noise is the simulator's. Three odometries, each world
drawn with several seeds (the world and the noise both change with the seed):
  odometry  sigma (x, y, alpha) = (0.1 m, 0.05 m, 0.03 rad) per 2 m step: the goal world
  rougher   (0.15 m, 0.08 m, 0.05 rad): 2.9 degrees per step; reported, no goal
  course    the course's (0.25 m, 0.1 m, 0.1 rad): 5.7 degrees per step, a gate at 10 m spans
            several landmarks; reported, no goal
Per method (the default --confirm, 1, against clutter): precision and recall of the pairings, the map's
confirmed landmarks against the true landmarks seen, the final mean landmark error (each true
landmark against the first landmark started from it), the filter's time per step, and the share
of returns with two or more landmarks inside their gate (how much the gates overlap).
Victoria Park (with gtsam installed): the file's ids withheld, jcbb's agreement with them: the
share of sightings whose decision matches the file (paired with the landmark started from the same
id, or starting the first landmark of an id).

Goals: jcbb precision >= 99.5%, recall >= 95%, map within 5% of the true landmarks seen, time per
step within 3x of nn's (odometry world); Victoria Park agreement >= 95% (an aim).

With ``--load N`` (default 2), the odometry world's first seed again beside N busy processes:
each method's time per step there against idle. slamviz's default configuration throughout.

    python benchmarks/association.py [--steps 500] [--no-victoria-park] [--load 2] [--json]
"""

from __future__ import annotations

import json
import time

import numpy as np
from busy import benchmark_parser, busy

from slamviz.core.association import AssociationConfig
from slamviz.core.evaluation import landmark_errors
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.models import family_of
from slamviz.core.models.course import Sigmas
from slamviz.core.records import Dataset
from slamviz.core.run import run_steps
from slamviz.dataset.simulate import Scenario, Sensor

ODOMETRY = Sigmas(sigma_x=0.1, sigma_y=0.05, sigma_alpha=0.03)
#: name -> (the simulator's and the filter's noise, the seeds its world is drawn with)
WORLDS = {
    "odometry": (ODOMETRY, (16833, 1, 2)),
    "rougher": (Sigmas(sigma_x=0.15, sigma_y=0.08, sigma_alpha=0.05), (16833, 1, 2)),
    "course": (Sigmas(), (16833,)),
}
METHODS = ("nn", "jcbb")
GOALS = {"precision": 0.995, "recall": 0.95, "map_error": 0.05, "time_ratio": 3.0, "victoria_park_agreement": 0.95}


def world(sigmas: Sigmas, steps: int, seed: int) -> Dataset:
    sensor = Sensor(max_range=10.0, fov=np.pi, detection=0.9, clutter=2.0)
    scenario = Scenario("grid", landmarks=200, steps=steps, sensor=sensor, sigmas=sigmas, seed=seed, hide_ids=True)
    return scenario.run().dataset("grid")


def measure(data: Dataset, config: FilterConfig) -> dict[str, object]:
    """One filter over ``data``: its association scores, map, errors, time and gate overlap."""
    engine = filter_for(data, config)
    overlapping = returns = 0
    start = time.perf_counter()
    for step in run_steps(engine, data):
        if (a := step.association) is not None:
            for r in a.returns:
                returns += 1
                overlapping += sum(d2 < a.gate_threshold for _, d2 in r.candidates) >= 2
    elapsed = time.perf_counter() - start
    tally = engine.tally
    errors = landmark_errors(engine, data.truth) if data.truth is not None and data.truth.landmarks else None
    seen = len(tally.seen)
    v = tally.verdicts
    sightings = sum(v.values())
    return {
        "precision": tally.precision,
        "recall": tally.recall,
        "map_landmarks": engine.confirmed,
        "true_landmarks_seen": seen,
        "map_error": abs(engine.confirmed - seen) / seen if seen else None,
        "agreement": (v["correct"] + v["new"]) / sightings if sightings else None,
        "mean_landmark_error_m": errors.mean_euclidean if errors is not None else None,
        "ms_per_step": 1000 * elapsed / (len(data.records) + 1),
        "gate_overlap": overlapping / returns if returns else 0.0,
        "verdicts": dict(v),
        "jcbb_nodes": tally.nodes,
        "budget_spent": tally.budget_spent,
    }


def victoria_park() -> dict[str, object] | None:
    """jcbb and nn on Victoria Park with the file's ids withheld (None without gtsam)."""
    from slamviz.dataset import load
    from slamviz.errors import SlamvizError

    try:
        data = load("victoria-park")
    except SlamvizError:
        return None
    base = FilterConfig(initial_pose_sigmas=family_of(data).pose_sigmas)
    out = {}
    for method in METHODS:
        for gate in (0.99, 0.9):
            config = FilterConfig(
                initial_pose_sigmas=base.initial_pose_sigmas, association=AssociationConfig(method, gate=gate)
            )
            out[f"{method} gate {gate}"] = measure(data, config)
    return out


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--no-victoria-park", action="store_true", help="skip Victoria Park (about a minute)")
    args = parser.parse_args()
    result: dict[str, object] = {"goals": GOALS, "worlds": {}}
    for name, (sigmas, seeds) in WORLDS.items():
        for seed in seeds:
            data = world(sigmas, args.steps, seed)
            result["worlds"][f"{name}, seed {seed}"] = {
                method: measure(data, FilterConfig(sigmas=sigmas, association=AssociationConfig(method)))
                for method in METHODS
            }
    goal_runs = [runs for name, runs in result["worlds"].items() if name.startswith("odometry")]
    jcbb = [runs["jcbb"] for runs in goal_runs]
    result["goal_world"] = {
        "worst_precision": min(r["precision"] for r in jcbb),
        "worst_recall": min(r["recall"] for r in jcbb),
        "worst_map_error": max(r["map_error"] for r in jcbb),
        "time_ratio": sum(r["jcbb"]["ms_per_step"] for r in goal_runs) / sum(r["nn"]["ms_per_step"] for r in goal_runs),
    }
    if not args.no_victoria_park:
        result["victoria_park"] = victoria_park()
    if args.load:
        sigmas, seeds = WORLDS["odometry"]
        data = world(sigmas, args.steps, seeds[0])
        with busy(args.load):
            loaded = {method: measure(data, FilterConfig(sigmas=sigmas, association=AssociationConfig(method)))
                      for method in METHODS}
        idle = result["worlds"][f"odometry, seed {seeds[0]}"]
        result[f"load {args.load}"] = {
            method: {"ms_per_step": r["ms_per_step"], "over_idle": r["ms_per_step"] / idle[method]["ms_per_step"]}
            for method, r in loaded.items()
        }
    if args.json:
        print(json.dumps(result))
        return
    print(f"200 landmarks 2-3 m apart, a 10 m / 180 deg sensor, clutter 2 per scan, detection 0.9, {args.steps} steps")
    for name, methods in result["worlds"].items():
        print(f"\n{name}")
        print(_table(methods))
    g = result["goal_world"]
    print(
        f"\ngoals, odometry world, jcbb, worst of its seeds: precision {g['worst_precision']:.4f} (>= 0.995), "
        f"recall {g['worst_recall']:.4f} (>= 0.95), map off by {100 * g['worst_map_error']:.1f}% (at most 5%); "
        f"time per step {g['time_ratio']:.2f}x nn's (at most 3)"
    )
    if result.get("victoria_park"):
        print("\nVictoria Park, the file's ids withheld (agreement: decisions that match the file's ids)")
        print(_table(result["victoria_park"], agreement=True))
    if args.load:
        loaded = result[f"load {args.load}"]
        print(f"\nunder a load of {args.load}, odometry world, seed {WORLDS['odometry'][1][0]}: " + ", ".join(
            f"{method} {r['ms_per_step']:.2f} ms/step ({r['over_idle']:.2f}x idle)" for method, r in loaded.items()))


def _table(rows: dict[str, dict], agreement: bool = False) -> str:
    head = f"{'':16s}{'precision':>10s}{'recall':>9s}{'map/true':>11s}{'error m':>9s}{'ms/step':>9s}{'overlap':>9s}"
    head += f"{'agreement':>11s}" if agreement else f"{'nodes':>9s}"
    lines = [head]
    for name, r in rows.items():
        error = f"{r['mean_landmark_error_m']:.3f}" if r["mean_landmark_error_m"] is not None else "n/a"
        line = (
            f"{name:16s}{r['precision']:10.4f}{r['recall']:9.4f}{r['map_landmarks']:>6d}/{r['true_landmarks_seen']:<4d}"
            f"{error:>9s}{r['ms_per_step']:9.2f}{r['gate_overlap']:9.3f}"
        )
        line += f"{r['agreement']:11.4f}" if agreement else f"{r['jcbb_nodes']:9d}"
        lines.append(line)
    return "\n".join(lines)


if __name__ == "__main__":
    main()
