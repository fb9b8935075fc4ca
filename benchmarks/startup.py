"""Start-up: ``slamviz eval`` next to ``python -c "import numpy"``, ``slamviz play`` next to
``python -c "import rerun"`` (the bundled data; the work is negligible next to start-up).

Goals: eval at most 2.5x the numpy import (eval does not import Rerun); play at most 2x the
Rerun import (aim 1.3x). Each pair runs alternately, several times, in this one machine state;
the figures are medians, and the ratios are what count on a shared, noisy machine. With
``--load N`` (default 2) the same again beside N busy processes. The play command is the README's
main job.

    python benchmarks/startup.py [--runs N] [--load 2] [--json]
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from busy import benchmark_parser, idle_and_loaded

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


def figures(runs: int) -> dict[str, float]:
    """The five commands' medians and the two ratios, in the machine's present state."""
    python = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "x.rrd")
        found = medians(
            {
                "python_pass_s": [python, "-c", "pass"],
                "import_numpy_s": [python, "-c", "import numpy"],
                "eval_s": [python, "-m", "slamviz", "eval", str(DATA)],
                "import_rerun_s": [python, "-c", "import rerun"],
                "play_s": [python, "-m", "slamviz", "play", str(DATA), "--truth", str(TRUTH), "--save", out],
            },
            runs,
        )
    found["eval_ratio"] = found["eval_s"] / found["import_numpy_s"]
    found["play_ratio"] = found["play_s"] / found["import_rerun_s"]
    return found


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--runs", type=int, default=9, help="runs of each command (default 9)")
    args = parser.parse_args()
    result = {"runs": args.runs, **idle_and_loaded(lambda: figures(args.runs), args.load)}
    if args.json:
        print(json.dumps(result))
        return
    states = [key for key in result if key != "runs"]
    print(f"{'median of ' + str(args.runs):28}" + "".join(f"{state:>10}" for state in states))
    rows = [("python -c pass", "python_pass_s", ""), ("python -c 'import numpy'", "import_numpy_s", ""),
            ("slamviz eval data/data.txt", "eval_s", ""), ("  / import numpy", "eval_ratio", "goal: at most 2.5"),
            ("python -c 'import rerun'", "import_rerun_s", ""), ("slamviz play data/data.txt", "play_s", ""),
            ("  / import rerun", "play_ratio", "goal: at most 2, aim 1.3")]
    for name, key, goal in rows:
        unit = "" if key.endswith("ratio") else " s"
        print(f"{name:28}" + "".join(f"{result[state][key]:>8.3f}{unit or '  '}" for state in states) + f"  {goal}")


if __name__ == "__main__":
    main()
