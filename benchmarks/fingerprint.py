"""Fingerprints of known-association runs, to show an engine change leaves results bit-identical.

For each dataset and each filter configuration (full and compressed form, sequential and batch
updates), the SHA-256 of every step's pose mean and covariance, every innovation's z_hat, nu and
NIS, and the final x and P, as bytes. Capture before a change, again after it, on one machine:

    python benchmarks/fingerprint.py [DATA ...] > before.txt     # then after the change:
    python benchmarks/fingerprint.py [DATA ...] | diff before.txt -

By default: the course files in ../shared/data (when there), the bundled data/data.txt, two
simulated logs (written here with fixed seeds) and Victoria Park (with the datasets extra).
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import slamviz
from slamviz.core.errors import SlamvizError
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.run import run_steps
from slamviz.core.steps import UpdateStep

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {
    "full/sequential": FilterConfig(),
    "full/batch": FilterConfig(update="batch"),
    "compressed/sequential": FilterConfig(form="compressed"),
}
SIMULATED = {"random.log": ["random", "--seed", "3"], "loop.log": ["loop", "--landmarks", "40", "--seed", "5"]}


def fingerprint(data: str, config: FilterConfig) -> str:
    """The SHA-256 of a run's numbers (module docstring)."""
    dataset = slamviz.load(data)
    engine = filter_for(dataset, config)
    digest = hashlib.sha256()
    for step in run_steps(engine, dataset):
        digest.update(np.ascontiguousarray(step.posterior.mean).tobytes())
        digest.update(np.ascontiguousarray(step.posterior.cov).tobytes())
        if isinstance(step, UpdateStep):
            for inn in step.innovations:
                digest.update(np.concatenate([inn.z_hat, inn.nu, [inn.nis]]).tobytes())
    digest.update(np.ascontiguousarray(engine.x).tobytes())
    digest.update(np.ascontiguousarray(engine.P).tobytes())
    return digest.hexdigest()


def default_data(folder: Path) -> list[str]:
    shared = sorted(str(p) for p in (ROOT.parent / "shared" / "data").glob("course_data*.txt"))
    simulated = []
    for name, args in SIMULATED.items():
        out = folder / name
        subprocess.run(["slamviz", "simulate", *args, "-o", str(out), "--format", "log"], check=True)
        simulated.append(str(out))
    return [*shared, str(ROOT / "data" / "data.txt"), *simulated, "victoria-park"]


def main(argv: list[str]) -> None:
    with tempfile.TemporaryDirectory() as folder:
        for data in argv or default_data(Path(folder)):
            for name, config in CONFIGS.items():
                try:
                    print(f"{Path(data).name:24} {name:22} {fingerprint(data, config)}", flush=True)
                except SlamvizError as exc:
                    print(f"{Path(data).name:24} {name:22} skipped: {exc}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
