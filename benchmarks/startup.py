"""Start-up: ``slamviz eval`` next to ``python -c "import numpy"``, ``slamviz play`` next to
``python -c "import rerun"`` (the bundled data; the work is negligible next to start-up).

Goals: eval at most 2.5x the numpy import (eval does not import Rerun); play at most 2x the
Rerun import (aim 1.3x). Each pair runs alternately, several times, in this one machine state;
the figures are medians, and the ratios are what count on a shared, noisy machine.

    python benchmarks/startup.py [--runs N] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "data.txt"
TRUTH = ROOT / "data" / "truth.txt"


def timed(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def medians(commands: dict[str, list[str]], runs: int) -> dict[str, float]:
    """Each command's median time over ``runs`` rounds, the commands alternating within a round."""
    for command in commands.values():
        timed(command)  # warm the file cache
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(runs):
        for name, command in commands.items():
            times[name].append(timed(command))
    return {name: statistics.median(t) for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=9, help="runs of each command (default 9)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    python = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "x.rrd")
        figures = medians(
            {
                "python_pass_s": [python, "-c", "pass"],
                "import_numpy_s": [python, "-c", "import numpy"],
                "eval_s": [python, "-m", "slamviz", "eval", str(DATA)],
                "import_rerun_s": [python, "-c", "import rerun"],
                "play_s": [python, "-m", "slamviz", "play", str(DATA), "--truth", str(TRUTH), "--save", out],
            },
            args.runs,
        )
    figures["eval_ratio"] = figures["eval_s"] / figures["import_numpy_s"]
    figures["play_ratio"] = figures["play_s"] / figures["import_rerun_s"]
    figures["runs"] = args.runs
    if args.json:
        print(json.dumps(figures))
        return
    print(f"python -c pass               {figures['python_pass_s']:.3f} s (median of {args.runs})")
    print(f"python -c 'import numpy'     {figures['import_numpy_s']:.3f} s")
    print(f"slamviz eval data/data.txt   {figures['eval_s']:.3f} s   ratio {figures['eval_ratio']:.2f} (goal: at most 2.5)")
    print(f"python -c 'import rerun'     {figures['import_rerun_s']:.3f} s")
    print(f"slamviz play data/data.txt   {figures['play_s']:.3f} s   ratio {figures['play_ratio']:.2f} (goal: at most 2, aim 1.3)")


if __name__ == "__main__":
    main()
