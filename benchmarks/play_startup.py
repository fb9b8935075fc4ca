"""How long ``slamviz play`` takes on the bundled data next to ``python -c "import rerun"``.

Issue: play must take at most 2x the bare import (the work must be negligible next to start-up).
Both commands run alternately, several times, in this one process's machine state; the figures
are medians, and the ratio is what counts on a shared, noisy machine.

    python benchmarks/play_startup.py [--runs N] [--json]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=7, help="runs of each command (default 7)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "x.rrd")
        play = [sys.executable, "-m", "slamviz", "play", str(DATA), "--truth", str(TRUTH), "--save", out]
        bare = [sys.executable, "-c", "import rerun"]
        timed(bare), timed(play)  # warm the file cache
        imports, plays = [], []
        for _ in range(args.runs):
            imports.append(timed(bare))
            plays.append(timed(play))
    result = {
        "import_rerun_s": statistics.median(imports),
        "play_s": statistics.median(plays),
        "runs": args.runs,
    }
    result["ratio"] = result["play_s"] / result["import_rerun_s"]
    if args.json:
        print(json.dumps(result))
    else:
        print(f"python -c 'import rerun'     {result['import_rerun_s']:.3f} s (median of {args.runs})")
        print(f"slamviz play data/data.txt   {result['play_s']:.3f} s (median of {args.runs})")
        print(f"ratio                        {result['ratio']:.2f}  (goal: at most 2)")


if __name__ == "__main__":
    main()
