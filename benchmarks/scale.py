"""The compressed EKF and forgetting against the full EKF, on a city (``simulate city``).

Part 1, the map sizes: a city of N trees (500, 1000, 2000, 5000) along streets on a 40 m grid. The
first measurement is a survey that sees every tree, so the map holds all N from the start; then
the robot drives its route round the blocks with a 10 m, 360 degree sensor (about seven trees per
update), one measurement per control of --step-length metres. The same data for every form:
  full                   every update downdates all of P
  compressed             the region (trees within 20 m) updated alone, one global update per phase
                         (the robot 9 m from the region's centre)
  compressed+forgetting  the same, forgetting trees farther than 60 m (once they are 5% of the map)
For each: total seconds, mean local-step milliseconds (the steps without a global update), time
per global update and how many, peak memory (each run in its own process: VmHWM), and the
largest difference of the compressed x and P from the full ones, relative to their largest entry.
Part 2, the update rate (--rates): at the largest size, the speed-up of compressed over full for several
step lengths (metres per update): updates per phase against the global updates' cost.
Part 3, bounded: 20,000 trees and 20,000 controls of 2 m, the full form with --max-landmarks 300
(the survey left out: the map grows as the robot drives); the filter's time and the simulation's,
peak memory, and the mean time per step in the first and the last quarter of the run.
Part 4, recording (--record-trees, default 5000): the compressed form on part 1's city, filtered
alone and then recorded as ``play --save`` records it (default cadences; the final flush and the
verification included; the blueprint made before the clock starts, as recording.py does: it is
start-up's, measured by startup.py), --record-pairs times after an untimed filter run: the medians of the two
times and of their ratio, and the .rrd's size.

Goals: compressed equals full to 1e-9; its local steps within 1.5x from 500 to 5000 trees; 10x
faster than full at 5000 trees (at a stated update rate); the bounded run under 2 minutes and
500 MB, its time per step not growing; the recording within 1.5x the filter's time and 300 MB.

With ``--load N`` (default 2), part 1's largest size and part 4 again with N busy processes
beside them. slamviz's default configuration throughout (BLAS threads by the work).

    python benchmarks/scale.py [--sizes 500,1000,2000,5000] [--steps 400] [--step-length 0.1]
                               [--rates 0.05,0.5] [--bounded 20000] [--record-trees 5000] [--record-pairs 3]
                               [--load 2] [--json]
"""

from __future__ import annotations

import json
import multiprocessing
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
from busy import benchmark_parser, busy

from slamviz.core.filters import FilterConfig, Forgetting, Region, filter_for
from slamviz.core.models.course import Sigmas
from slamviz.core.records import Dataset, measurement
from slamviz.core.run import run_steps
from slamviz.dataset.simulate import Sensor, city_world, rngs, simulate, true_measure

#: Odometry and sensor noise of a wheeled robot with a laser: the simulator's and the filter's.
SIGMAS = Sigmas(sigma_x=0.05, sigma_y=0.02, sigma_alpha=0.005, sigma_beta=0.01, sigma_r=0.05)
REGION = Region(radius=20.0, leave=9.0)

FORMS = {
    "full": FilterConfig(sigmas=SIGMAS, initial_pose_sigmas=(1e-3,) * 3),
    "compressed": FilterConfig(sigmas=SIGMAS, initial_pose_sigmas=(1e-3,) * 3, form="compressed", region=REGION),
    "compressed+forgetting": FilterConfig(
        sigmas=SIGMAS, initial_pose_sigmas=(1e-3,) * 3, form="compressed", region=REGION, forgetting=Forgetting(beyond=60.0)
    ),
}


def city(trees: int, steps: int, step_length: float, survey: bool, seed: int = 7) -> Dataset:
    """The city's run; with ``survey`` the first measurement sees every tree (with the sensor's noise)."""
    world_rng, noise_rng = rngs(seed)
    world = city_world(trees, steps, world_rng, step_length=step_length)
    sim = simulate(world, SIGMAS, noise_rng, Sensor(10.0, 2 * np.pi))
    first = sim.first
    if survey:
        pose = sim.truth.poses[0]
        z = np.array([true_measure(pose, tree) for tree in world.landmarks])
        z += noise_rng.normal(size=z.shape) * [SIGMAS.sigma_beta, SIGMAS.sigma_r]
        first = measurement(tuple(range(trees)), z, 1)
    return Dataset("city", "log", trees, first, sim.records, sim.truth)


def run_form(args: tuple) -> dict[str, object]:
    """One form over one city, in a fresh process (its peak memory is its own)."""
    trees, steps, step_length, survey, form, forgetting = args
    made = time.perf_counter()
    data = city(trees, steps, step_length, survey)
    made = time.perf_counter() - made
    config = FORMS[form] if forgetting is None else FilterConfig(
        sigmas=SIGMAS, initial_pose_sigmas=(1e-3,) * 3, form=form, region=REGION, forgetting=forgetting
    )
    engine = filter_for(data, config)
    step_times, local = [], []
    start = last = time.perf_counter()
    before = 0
    for _ in run_steps(engine, data):
        now = time.perf_counter()
        step_times.append(now - last)
        last = now
        updates = len(getattr(engine, "updates", ()))
        if updates == before:
            local.append(step_times[-1])
        before = updates
    total = time.perf_counter() - start
    updates = [u.seconds for u in getattr(engine, "updates", ()) if u.reason != "end of the run"]
    quarter = len(step_times) // 4
    out = {
        "trees": trees, "steps": len(data.records) + 1, "form": form, "total_s": total, "simulation_s": made,
        "mean_local_step_ms": 1000 * float(np.mean(local[1:])) if len(local) > 1 else None,
        "global_updates": len(updates), "mean_global_update_s": float(np.mean(updates)) if updates else None,
        "peak_mib": peak_mib(),
        "landmarks_at_end": len(engine.landmark_ids),
        "first_quarter_ms": 1000 * float(np.mean(step_times[1:quarter])) if quarter > 1 else None,
        "last_quarter_ms": 1000 * float(np.mean(step_times[-quarter:])) if quarter > 1 else None,
    }
    if form in ("full", "compressed") and forgetting is None:  # compared by ``difference``, then dropped
        out["state"] = (engine.landmark_ids, engine.x.copy(), engine.P.copy())
    return out


def record_form(args: tuple) -> dict[str, object]:
    """The compressed form over one city, filtered alone, then recorded to a file as ``play``
    records it, ``pairs`` times one after the other, after one filter run untimed (the medians: a
    shared machine's speed varies by 1.5x from one minute to the next, and a pair's two runs see
    the same minute; the first run in a process pays for its memory: this VM's first touch of
    800 MB of P took 5 s more); in a fresh process (rerun is imported here alone: the other parts'
    peak memory leaves it out)."""
    from slamviz.sinks.rerun.blueprint import play_blueprint
    from slamviz.sinks.rerun.output import recording_file
    from slamviz.sinks.rerun.record import record_run

    trees, steps, step_length, pairs = args
    data = city(trees, steps, step_length, True)
    config = FORMS["compressed"]
    runs = []
    for i in range(pairs + 1):
        start = time.perf_counter()
        for _ in run_steps(filter_for(data, config), data):
            pass
        filter_only = time.perf_counter() - start
        if i == 0:
            continue
        blueprint = play_blueprint(data, config)  # start-up's (startup.py), as in recording.py
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "city.rrd"
            start = time.perf_counter()
            with recording_file(out, blueprint) as rec:
                record_run(rec, data, config)
            recording = time.perf_counter() - start
            size = out.stat().st_size / 2**20
        runs.append((filter_only, recording, recording / filter_only))
    filter_only, recording, ratio = np.median(runs, axis=0)
    return {"trees": trees, "steps": len(data.records) + 1, "pairs": pairs, "filter_only_s": float(filter_only),
            "recording_s": float(recording), "ratio": float(ratio), "rrd_mib": size}


def peak_mib() -> float:
    """This process's peak resident memory: VmHWM, which starts afresh at exec (ru_maxrss carries
    the parent's over a fork and an exec, and the parent here has held whole P's)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def in_process(args: tuple, job=run_form) -> dict[str, object]:
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(job, (args,))


def difference(full: dict, compressed: dict) -> float:
    """The largest |compressed - full| entry of x and P, over the largest |full| entry of each."""
    ids, x, P = full.pop("state")
    ids_c, x_c, P_c = compressed.pop("state")
    assert ids == ids_c
    return max(np.abs(x_c - x).max() / np.abs(x).max(), np.abs(P_c - P).max() / np.abs(P).max())


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--sizes", default="500,1000,2000,5000")
    parser.add_argument("--steps", type=int, default=400, help="controls after the survey (default 400)")
    parser.add_argument(
        "--step-length", type=float, default=0.1, help="metres per control and update (default 0.1: 10 Hz at 1 m/s)"
    )
    parser.add_argument("--rates", default="0.05,0.5", help="step lengths for part 2 (empty: skip)")
    parser.add_argument("--bounded", type=int, default=20000, metavar="N",
                        help="part 3's trees and controls (default 20000; 0: skip)")
    parser.add_argument("--record-trees", type=int, default=5000, help="part 4's city (0: skip)")
    parser.add_argument("--record-pairs", type=int, default=3, help="part 4's pairs of runs (default 3)")
    args = parser.parse_args()
    result: dict[str, object] = {"step_length": args.step_length}
    sizes = [int(v) for v in args.sizes.split(",")]
    rows = []
    for trees in sizes:
        runs = {form: in_process((trees, args.steps, args.step_length, True, form, None)) for form in FORMS}
        runs["full"]["max_relative_difference"] = None
        runs["compressed"]["max_relative_difference"] = difference(runs["full"], runs["compressed"])
        rows.append(runs)
        if not args.json:
            _print_size(runs)
    result["sizes"] = rows
    local = [r["compressed"]["mean_local_step_ms"] for r in rows]
    result["local_step_ratio"] = max(local) / min(local)
    result["speedup_at_largest"] = rows[-1]["full"]["total_s"] / rows[-1]["compressed"]["total_s"]
    rates = []
    for step_length in [float(v) for v in args.rates.split(",") if v]:
        pair = {form: in_process((sizes[-1], args.steps, step_length, True, form, None)) for form in ("full", "compressed")}
        difference(pair["full"], pair["compressed"])
        speedup = pair["full"]["total_s"] / pair["compressed"]["total_s"]
        rates.append({"step_length": step_length, "full_s": pair["full"]["total_s"],
                      "compressed_s": pair["compressed"]["total_s"], "speedup": speedup,
                      "global_updates": pair["compressed"]["global_updates"]})
        if not args.json:
            print(f"  {sizes[-1]} trees, {step_length:g} m per update: full {pair['full']['total_s']:.1f} s, "
                  f"compressed {pair['compressed']['total_s']:.1f} s, {speedup:.1f}x ({pair['compressed']['global_updates']} global updates)")
    result["rates"] = rates
    if args.bounded:
        bounded = in_process((args.bounded, args.bounded, 2.0, False, "full", Forgetting(most=300)))
        result["bounded"] = bounded
        if not args.json:
            print(f"\nbounded: {args.bounded} trees x {args.bounded} controls, full, --max-landmarks 300: filter {bounded['total_s']:.1f} s "
                  f"(simulation {bounded['simulation_s']:.1f} s) "
                  f"(goal < 120), peak {bounded['peak_mib']:.0f} MiB (goal < 500); per step {bounded['first_quarter_ms']:.2f} ms "
                  f"in the first quarter, {bounded['last_quarter_ms']:.2f} ms in the last; {bounded['landmarks_at_end']} landmarks kept")
    if args.record_trees:
        recorded = in_process((args.record_trees, args.steps, args.step_length, args.record_pairs), record_form)
        result["recording"] = recorded
        if not args.json:
            print(f"\nrecording: {recorded['trees']} trees, compressed, {recorded['steps']} steps: filter alone "
                  f"{recorded['filter_only_s']:.2f} s, recorded {recorded['recording_s']:.2f} s, ratio "
                  f"{recorded['ratio']:.2f} (goal at most 1.5) (medians of {recorded['pairs']} pairs), "
                  f"rrd {recorded['rrd_mib']:.1f} MiB (goal under 300)")
    if args.load:
        with busy(args.load):
            pair = {form: in_process((sizes[-1], args.steps, args.step_length, True, form, None))
                    for form in ("full", "compressed")}
            difference(pair["full"], pair["compressed"])
            loaded = {"trees": sizes[-1], "full_s": pair["full"]["total_s"], "compressed_s": pair["compressed"]["total_s"],
                      "speedup": pair["full"]["total_s"] / pair["compressed"]["total_s"]}
            if args.record_trees:
                loaded["recording"] = in_process((args.record_trees, args.steps, args.step_length, args.record_pairs),
                                                 record_form)
        result[f"load {args.load}"] = loaded
        if not args.json:
            print(f"\nunder a load of {args.load}: {sizes[-1]} trees, full {loaded['full_s']:.1f} s, compressed "
                  f"{loaded['compressed_s']:.1f} s, {loaded['speedup']:.1f}x" + (
                      f"; recording ratio {loaded['recording']['ratio']:.2f}" if args.record_trees else ""))
    if args.json:
        print(json.dumps(result))
        return
    print(f"\ncompressed local steps, largest / smallest over the sizes: {result['local_step_ratio']:.2f} (goal at most 1.5)")
    print(f"compressed vs full at {sizes[-1]} trees: {result['speedup_at_largest']:.1f}x (goal at least 10)")


def _print_size(runs: dict[str, dict]) -> None:
    first = runs["full"]
    print(f"\n{first['trees']} trees, {first['steps']} steps")
    for form, r in runs.items():
        local = f"{r['mean_local_step_ms']:.2f}" if r["mean_local_step_ms"] is not None else "n/a"
        gu = f"{r['global_updates']} x {r['mean_global_update_s']:.3f} s" if r["mean_global_update_s"] else "none"
        diff = f"  max rel diff {r['max_relative_difference']:.1e}" if r.get("max_relative_difference") is not None else ""
        print(f"  {form:22s} {r['total_s']:8.2f} s   local step {local:>7s} ms   global updates {gu:18s} "
              f"peak {r['peak_mib']:6.0f} MiB{diff}")


if __name__ == "__main__":
    main()
