"""Bearing-only SLAM's consistency beside range-bearing SLAM's, on the same simulated world.

The world: ``simulate random`` with 50 landmarks in a 30 m box, 60 steps of 2 m, every landmark
seen from everywhere; odometry noise sigma (x, y, alpha) = (0.1 m, 0.05 m, 0.03 rad) per step,
bearing noise 0.01 rad, range noise 0.08 m, the filter's noise the simulator's; the true start
drawn from a tight prior (1 mm, 1 mrad) so that the heading's unobservability does not decide the
NEES. The same runs (world and noise draws) for both sensors; the bearing-only sensor sees the
range-bearing sensor's bearings. Per sensor: the share of steps whose average pose NEES (3 dof)
over the runs is inside the two-sided 95% band, the median and largest average NEES, and the
share of the landmarks in the map at the end (the first 5 runs, or fewer with ``--runs``): a filter that maps nothing is dead
reckoning, consistent and useless, and dead reckoning alone is in band at 88.6% of the steps
where range-bearing is.

Goal: bearing-only in band wherever range-bearing is (the share of range-bearing's in-band steps
where bearing-only is in band too: 100%). With ``--load N`` the bearing-only study's time again
beside N busy processes.

    python benchmarks/bearing_only.py [--runs 50] [--load 2] [--json]
"""

from __future__ import annotations

import json
import time

import numpy as np
from busy import benchmark_parser, busy

from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.models.course import Sigmas
from slamviz.core.run import run
from slamviz.dataset.simulate import Scenario, Sensor
from slamviz.studies.montecarlo import monte_carlo

SIGMAS = Sigmas(sigma_x=0.1, sigma_y=0.05, sigma_alpha=0.03)
PRIOR = (1e-3, 1e-3, 1e-3)


def scenario(bearing_only: bool) -> Scenario:
    return Scenario("random", landmarks=50, sensor=Sensor(bearing_only=bearing_only), sigmas=SIGMAS, start_sigmas=PRIOR)


CONFIG = FilterConfig(sigmas=SIGMAS, initial_pose_sigmas=PRIOR)


def mapped(bearing_only: bool, runs: int = 5) -> float:
    """The share of the 50 landmarks in the map at the end, over the first ``runs`` runs."""
    return float(np.mean([len(run(filter_for(data, CONFIG), data).landmark_ids) / 50
                          for data in (scenario(bearing_only).run(i).dataset() for i in range(runs))]))


def study(bearing_only: bool, runs: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(in band per step, average NEES per step, seconds)."""
    started = time.perf_counter()
    result = monte_carlo(scenario(bearing_only), CONFIG, runs)
    mean = np.asarray(result.nees.mean)
    low, high = result.nees.bands[:, 0], result.nees.bands[:, 1]
    return (mean >= low) & (mean <= high), mean, time.perf_counter() - started


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--runs", type=int, default=50, help="Monte Carlo runs per sensor (default %(default)s)")
    args = parser.parse_args()
    rows = {}
    for name, bearing_only in (("range-bearing", False), ("bearing-only", True)):
        inside, mean, seconds = study(bearing_only, args.runs)
        rows[name] = {"in_band": float(inside.mean()), "median_nees": float(np.median(mean)), "max_nees": float(mean.max()),
                      "seconds": seconds, "mapped": mapped(bearing_only, min(5, args.runs)), "inside": inside}
    reference = rows["range-bearing"]["inside"]
    both = float(rows["bearing-only"]["inside"][reference].mean()) if reference.any() else float("nan")
    out = {name: {k: v for k, v in row.items() if k != "inside"} for name, row in rows.items()}
    out["bearing_in_band_where_range_bearing_is"] = both
    if args.load:
        with busy(args.load):
            out[f"load {args.load}"] = {"bearing_only_s": study(True, args.runs)[2]}
    if args.json:
        print(json.dumps(out))
        return
    print(f"{args.runs} runs, 50 landmarks, 95% band of the average pose NEES (3 dof)")
    for name in ("range-bearing", "bearing-only"):
        r = out[name]
        print(f"  {name:14} in band at {r['in_band']:6.1%} of steps; average NEES median {r['median_nees']:.1f}, "
              f"max {r['max_nees']:.1f}; {r['mapped']:.0%} of the landmarks mapped; {r['seconds']:.1f} s")
    print(f"  bearing-only in band where range-bearing is: {both:.1%} (goal 100%)")
    if args.load:
        print(f"  bearing-only study beside {args.load} busy processes: {out[f'load {args.load}']['bearing_only_s']:.1f} s")


if __name__ == "__main__":
    main()
