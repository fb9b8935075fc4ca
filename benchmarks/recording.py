"""Recording at scale: a simulated 1000-landmark run of 500 steps, filtered alone and recorded.

The world: 1000 landmarks in a 60 m box and a wandering path of 250 controls (500 steps with
the measurements). The first measurement sees every landmark, so the map has all 1000 from the
start; each later one keeps the 20 nearest (partial observations by id).
  filter_only_s  the engine over the parsed data, nothing recorded
  recording_s    play's recording of the same run to a file (heatmaps at the default cadence),
                 including the final flush and the verification
  rrd_mib        the recording's size
Goal: recording_s at most 1.3 x filter_only_s, and at most 200 MiB.

    python benchmarks/recording.py [--landmarks 1000] [--controls 250] [--json]

BLAS runs on one thread unless OPENBLAS_NUM_THREADS says otherwise: on a shared 2-core machine a
threaded OpenBLAS stalls on every call while the other core is busy (a 1000-landmark step took
up to 15x longer), and the goals are ratios of figures measured alike.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads BLAS (see above)

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.records import Dataset, Measurement, measurement
from slamviz.core.run import run
from slamviz.dataset.simulate import Sensor, random_world, rngs, simulate
from slamviz.sinks.rerun.blueprint import play_blueprint
from slamviz.sinks.rerun.output import recording_file
from slamviz.sinks.rerun.record import record_run


def scenario(landmarks: int, controls: int, observed: int = 20) -> Dataset:
    world_rng, noise_rng = rngs(7)
    world = random_world(landmarks, controls, world_rng, size=60.0)
    sim = simulate(world, FilterConfig().sigmas, noise_rng, Sensor())
    records = tuple(nearest(r, observed) if isinstance(r, Measurement) else r for r in sim.records)
    return Dataset("simulated", "log", landmarks, sim.first, records, sim.truth)


def nearest(m: Measurement, count: int) -> Measurement:
    """``m`` keeping only its ``count`` shortest ranges, in id order."""
    keep = np.sort(np.argsort(m.z[:, 1])[:count])
    return measurement(tuple(m.landmark_ids[i] for i in keep), m.z[keep], m.line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--landmarks", type=int, default=1000)
    parser.add_argument("--controls", type=int, default=250)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    data = scenario(args.landmarks, args.controls)
    seen = [len(r.landmark_ids) for r in data.records if hasattr(r, "landmark_ids")]
    config = FilterConfig()
    start = time.perf_counter()
    engine = run(EkfSlam(config), data)
    filter_only = time.perf_counter() - start
    blueprint = play_blueprint(data, config)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "big.rrd"
        start = time.perf_counter()
        with recording_file(out, blueprint) as rec:
            record_run(rec, data, config)
        recording = time.perf_counter() - start
        size = out.stat().st_size / 2**20
    result = {
        "landmarks_mapped": len(engine.landmark_ids), "steps": len(data.records) + 1,
        "observed_per_update": float(np.mean(seen)), "filter_only_s": filter_only,
        "recording_s": recording, "ratio": recording / filter_only, "rrd_mib": size,
        "blas_threads": os.environ["OPENBLAS_NUM_THREADS"],
    }
    if args.json:
        print(json.dumps(result))
        return
    print(f"BLAS threads: {result['blas_threads']}")
    print(f"{result['landmarks_mapped']} landmarks mapped, {result['steps']} steps, "
          f"{result['observed_per_update']:.1f} observed per update on average")
    print(f"filter only   {filter_only:7.2f} s")
    print(f"recording     {recording:7.2f} s   ratio {recording / filter_only:.2f} (goal: at most 1.3)")
    print(f"rrd           {size:7.1f} MiB (goal: at most 200)")


if __name__ == "__main__":
    main()
