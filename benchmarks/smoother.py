"""The smoother beside the EKF (``play --smoother isam2``), as users run it: the command line.

  play_s           ``slamviz play DATA --save`` (the EKF's recording alone), the best of two runs
  smoother_s       the same with ``--smoother isam2`` (its default cadence), the best of two runs
  ratio            smoother_s / play_s, each pair run back to back
  from_optimum_m   the smoother's last estimate, after its final relinearisation, against gtsam's
                   batch optimum (``slamviz compare``'s): the largest |position| difference over every
                   pose and landmark (in this process, no recording)
Goals (Victoria Park): ratio at most 3; from_optimum_m at most 1e-4. The course's bundled data
beside it. The timings again with ``--load N`` busy processes beside both.

    python benchmarks/smoother.py [--no-victoria-park] [--load 2] [--json]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from busy import benchmark_parser, busy

from slamviz.core.filters import FilterConfig
from slamviz.core.models import family_of
from slamviz.dataset import load
from slamviz.studies.batch import solve_batch
from slamviz.studies.smoother import Smoother

BUNDLED = str(Path(__file__).resolve().parents[1] / "data" / "data.txt")


def play_seconds(data: str, *extra: str) -> float:
    with tempfile.TemporaryDirectory() as folder:
        began = time.perf_counter()
        subprocess.run([sys.executable, "-m", "slamviz", "play", data, "--save", str(Path(folder) / "r.rrd"), *extra],
                       check=True, capture_output=True)
        return time.perf_counter() - began


def timings(data: str) -> dict[str, float]:
    alone, smoothed = [], []
    for _ in range(2):  # interleaved: each pair sees the same machine
        alone.append(play_seconds(data))
        smoothed.append(play_seconds(data, "--smoother", "isam2"))
    return {"play_s": min(alone), "smoother_s": min(smoothed), "ratio": min(smoothed) / min(alone)}


def from_optimum(data: str) -> float:
    dataset = load(data)
    config = FilterConfig(initial_pose_sigmas=family_of(dataset).pose_sigmas)
    smoother = Smoother(dataset, config)
    for record in (dataset.first, *dataset.records):
        smoother.add(record)
    final, _, _ = smoother.relinearise()
    batch = solve_batch(dataset, config)
    poses = np.abs(final.poses[:, :2] - batch.poses[:, :2]).max()
    landmarks = max(np.abs(final.landmarks[j] - l).max() for j, l in batch.landmarks.items())
    return float(max(poses, landmarks))


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--no-victoria-park", action="store_true", help="the course's bundled data only")
    args = parser.parse_args()
    result = {}
    datasets = [("course (bundled)", BUNDLED)] + ([] if args.no_victoria_park else [("victoria-park", "victoria-park")])
    for name, data in datasets:
        figures = timings(data) | {"from_optimum_m": from_optimum(data)}
        if args.load:
            with busy(args.load):
                figures[f"load {args.load}"] = timings(data)
        result[name] = figures
    if args.json:
        print(json.dumps(result))
        return
    for name, f in result.items():
        print(f"{name}: play {f['play_s']:.1f} s, with the smoother {f['smoother_s']:.1f} s, ratio {f['ratio']:.2f} "
              f"(goal <= 3); smoother after relinearising vs batch optimum {f['from_optimum_m']:.1e} m (goal <= 1e-4)")
        if args.load:
            loaded = f[f"load {args.load}"]
            print(f"  beside {args.load} busy processes: play {loaded['play_s']:.1f} s, with the smoother "
                  f"{loaded['smoother_s']:.1f} s, ratio {loaded['ratio']:.2f}")


if __name__ == "__main__":
    main()
