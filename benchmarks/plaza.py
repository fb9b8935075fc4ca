"""Range-only SLAM on the CMU Plaza datasets: the EKF against gtsam's batch optimum and the truth.

For plaza1 and plaza2 (gtsam's wheel ships them; ``dataset.plaza`` states the noise), slamviz's
default configuration: the EKF's path RMS error against the true poses, the batch optimum's
(``studies.batch``: the same prior, odometry and range factors, Levenberg-Marquardt), the EKF's
RMS distance from the batch path, dead reckoning's error for scale, each beacon's error, and the
beacons' initialisations (each should enter the state exactly once, none left waiting). Positions
only; every pose of the trajectory counts.

Goals: the EKF's error against the truth within 1.5x the batch optimum's; every beacon initialised,
none twice. With ``--load N`` the EKF's time again beside N busy processes.

    python benchmarks/plaza.py [--datasets plaza1,plaza2] [--load 2] [--json]
"""

from __future__ import annotations

import json
import time

import numpy as np
from busy import benchmark_parser, busy

import slamviz
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.models import family_of
from slamviz.core.records import Measurement
from slamviz.core.run import run_steps
from slamviz.core.steps import InitStep, UpdateStep
from slamviz.studies.batch import solve_batch

GOAL_RATIO = 1.5


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a[:, :2] - b[:, :2]) ** 2, axis=1))))


def ekf_run(dataset, config: FilterConfig) -> tuple[np.ndarray, object, list[int], float]:
    """(the pose after each control, the filter, every initialisation's landmark, seconds)."""
    engine = filter_for(dataset, config)
    started, poses, placed = time.perf_counter(), [], []
    for step in run_steps(engine, dataset):
        if isinstance(step, InitStep):
            placed += step.landmarks
            poses.append(step.posterior.mean)
        elif isinstance(step, UpdateStep):
            placed += step.initialised
        else:
            poses.append(step.posterior.mean)
    return np.array(poses), engine, placed, time.perf_counter() - started


def measure(name: str, load: int) -> dict:
    dataset = slamviz.load(name)
    config = FilterConfig(initial_pose_sigmas=family_of(dataset).pose_sigmas)
    at_controls = [0] + [i + 1 for i, r in enumerate(dataset.records) if not isinstance(r, Measurement)]
    truth = dataset.truth.poses[at_controls]
    ekf, engine, placed, seconds = ekf_run(dataset, config)
    batch = solve_batch(dataset, config)
    dead = family_of(dataset).make(config.sigmas).dead_reckoning(np.zeros(3), dataset.records)
    beacons = {
        j: float(np.hypot(*(engine.landmark_means()[engine.landmark_ids.index(j)] - dataset.truth.landmarks[j])))
        for j in sorted(dataset.truth.landmarks) if j in engine.landmark_ids
    }
    row = {
        "dataset": name, "poses": len(truth), "ranges": sum(isinstance(r, Measurement) for r in dataset.records),
        "ekf_rms_truth": rms(ekf, truth), "batch_rms_truth": rms(batch.poses, truth), "ekf_rms_batch": rms(ekf, batch.poses),
        "dead_reckoning_rms_truth": rms(dead, truth), "beacon_errors": beacons,
        "initialisations": {j: placed.count(j) for j in sorted(dataset.truth.landmarks)},
        "waiting": engine.initialiser.waiting(), "ekf_s": seconds, "batch_s": batch.seconds,
    }
    row["ratio"] = row["ekf_rms_truth"] / row["batch_rms_truth"]
    row["beacons_once"] = all(n == 1 for n in row["initialisations"].values()) and not row["waiting"]
    if load:
        with busy(load):
            row["ekf_s_load"] = ekf_run(dataset, config)[3]
    return row


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--datasets", default="plaza1,plaza2", help="comma-separated names (default %(default)s)")
    args = parser.parse_args()
    rows = [measure(name, args.load) for name in args.datasets.split(",")]
    if args.json:
        print(json.dumps({"rows": rows, "goal_ratio": GOAL_RATIO}))
        return
    for r in rows:
        print(f"{r['dataset']}: {r['poses']} poses, {r['ranges']} ranges")
        print(f"  path RMS error against the truth: EKF {r['ekf_rms_truth']:.2f} m, batch optimum {r['batch_rms_truth']:.2f} m "
              f"(ratio {r['ratio']:.2f}, goal <= {GOAL_RATIO}), dead reckoning {r['dead_reckoning_rms_truth']:.2f} m")
        print(f"  EKF path RMS distance from the batch optimum: {r['ekf_rms_batch']:.2f} m")
        print("  beacon errors (m): " + ", ".join(f"B{j} {e:.2f}" for j, e in r["beacon_errors"].items()))
        print(f"  initialisations per beacon: {r['initialisations']}, waiting at the end: {r['waiting'] or 'none'}"
              f" -> {'every beacon once' if r['beacons_once'] else 'NOT every beacon once'}")
        load = f", {r['ekf_s_load']:.2f} s beside {args.load} busy processes" if "ekf_s_load" in r else ""
        print(f"  time: EKF {r['ekf_s']:.2f} s{load}; batch {r['batch_s']:.2f} s")


if __name__ == "__main__":
    main()
