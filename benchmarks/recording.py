"""Recording at scale: a simulated 1000-landmark run of 500 steps, filtered alone and recorded.

The world: 1000 landmarks in a 60 m box and a wandering path of 250 controls (500 steps with
the measurements). The first measurement sees every landmark, so the map has all 1000 from the
start; each later one keeps the 20 nearest (partial observations by id).
  filter_only_s  the engine over the parsed data, nothing recorded
  recording_s    play's recording of the same run to a file (heatmaps at the default cadence),
                 including the final flush and the verification
  rrd_mib        the recording's size
  filter_inside_s  the filter's own operations inside the recording (a timing layer around it)
  recorder_s     recording_s - filter_inside_s: what recording adds (the recorder, Rerun's
                 logging calls, the flush and the verification)
Goal: recording_s at most 1.3 x filter_only_s, and at most 200 MiB (idle). Each state measures
``--pairs`` pairs (filter, then recording) one after the other and prints the median of their
ratios and times: a shared machine's memory bandwidth varies by 2x from one minute to the next,
and a pair's two runs see the same minute. Even so the filter alone can take 30% more or less
than the same filter inside the recording a few seconds later, so the recorder's own share is
printed beside the ratio: 1 + recorder_s / filter_only_s, the ratio the recording would have
with the filter's time the same in both runs. Both figures again with ``--load N`` busy
processes beside them; slamviz's default configuration throughout.

    python benchmarks/recording.py [--landmarks 1000] [--controls 250] [--pairs 3] [--load 2] [--json]
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np
from busy import benchmark_parser, busy

from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.filters.layer import Layer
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


class Timed(Layer):
    """The engine, with the time its operations take summed in ``seconds``."""

    def __init__(self, engine: EkfSlam) -> None:
        super().__init__(engine)
        self.seconds = 0.0

    def initialise(self, measurement):
        return self._timed(self.engine.initialise, measurement)

    def predict(self, control):
        return self._timed(self.engine.predict, control)

    def update(self, measurement, on_correction=None):
        return self._timed(self.engine.update, measurement, on_correction)

    def _timed(self, operation, *args):
        start = time.perf_counter()
        try:
            return operation(*args)
        finally:
            self.seconds += time.perf_counter() - start


def measure(data: Dataset, pairs: int) -> dict[str, float]:
    """The median of ``pairs`` pairs' figures (``pair``)."""
    runs = [pair(data) for _ in range(pairs)]
    return {key: float(np.median([r[key] for r in runs])) if isinstance(value, float) else value
            for key, value in runs[0].items()}


def pair(data: Dataset) -> dict[str, float]:
    """The filter alone, then play's recording of the same run to a file."""
    config = FilterConfig()
    start = time.perf_counter()
    engine = run(EkfSlam(config), data)
    filter_only = time.perf_counter() - start
    blueprint = play_blueprint(data, config)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "big.rrd"
        start = time.perf_counter()
        timed = Timed(EkfSlam(config))
        with recording_file(out, blueprint) as rec:
            record_run(rec, data, config, filter=timed)
        recording = time.perf_counter() - start
        size = out.stat().st_size / 2**20
    recorder = recording - timed.seconds
    return {"landmarks_mapped": len(engine.landmark_ids), "filter_only_s": filter_only, "recording_s": recording,
            "ratio": recording / filter_only, "rrd_mib": size, "filter_inside_s": timed.seconds,
            "recorder_s": recorder, "recorder_share": 1 + recorder / filter_only}


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--landmarks", type=int, default=1000)
    parser.add_argument("--controls", type=int, default=250)
    parser.add_argument("--pairs", type=int, default=3, help="pairs measured in each state (default 3)")
    args = parser.parse_args()
    data = scenario(args.landmarks, args.controls)
    seen = [len(r.landmark_ids) for r in data.records if hasattr(r, "landmark_ids")]
    result = {"steps": len(data.records) + 1, "observed_per_update": float(np.mean(seen)), "idle": measure(data, args.pairs)}
    if args.load:
        with busy(args.load):
            result[f"load {args.load}"] = measure(data, args.pairs)
    if args.json:
        print(json.dumps(result))
        return
    print(f"{result['idle']['landmarks_mapped']} landmarks mapped, {result['steps']} steps, "
          f"{result['observed_per_update']:.1f} observed per update on average")
    for state in [key for key in result if key == "idle" or key.startswith("load")]:
        r = result[state]
        goal = " (goal: at most 1.3)" if state == "idle" else ""
        print(f"{state:>7}: filter only {r['filter_only_s']:6.2f} s, recording {r['recording_s']:6.2f} s, "
              f"ratio {r['ratio']:.2f}{goal} (medians of {args.pairs} pairs), rrd {r['rrd_mib']:.1f} MiB (goal: at most 200)")
        print(f"{'':>7}  the filter inside the recording {r['filter_inside_s']:6.2f} s, what recording adds "
              f"{r['recorder_s']:.2f} s: 1 + that / the filter alone = {r['recorder_share']:.2f}")


if __name__ == "__main__":
    main()
