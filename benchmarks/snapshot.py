"""How long ``slamviz snapshot`` takes, end to end (the command as a user runs it: the viewer's
start, the load, the paused time, the capture once two in a row agree), on the course run and on
Victoria Park at its last step.

    python benchmarks/snapshot.py [--repeat 3] [--json]

Goals: the course recording's shot in at most 2.5 s; Victoria Park's last step within 30 s
(skipped without gtsam's datasets: pip install 'slamviz[datasets]').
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

ROOT = Path(__file__).resolve().parent.parent


def slamviz(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slamviz", *args], capture_output=True, text=True)


def timed_shot(recording: Path, out: Path, *args: str) -> float | str:
    """The shot's seconds, or what it failed with."""
    start = time.perf_counter()
    result = slamviz("snapshot", str(recording), "-o", str(out), *args)
    seconds = time.perf_counter() - start
    return seconds if result.returncode == 0 else f"failed after {seconds:.1f} s: {result.stderr.strip()}"


def shown(value: float | str) -> str:
    return f"{value:.2f} s" if isinstance(value, float) else value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        course = folder / "course.rrd"
        data = ROOT / "data"
        slamviz("play", str(data / "data.txt"), "--truth", str(data / "truth.txt"), "--save", str(course))
        for name, view in (("course_history_s", ["--view", "History"]), ("course_layout_s", [])):
            times = [timed_shot(course, folder / "shot.png", *view) for _ in range(args.repeat)]
            done = [t for t in times if isinstance(t, float)]
            result[name] = statistics.median(done) if len(done) == len(times) else next(t for t in times if isinstance(t, str))
        park = folder / "vp.rrd"
        made = slamviz("play", "victoria-park", "--save", str(park))
        if made.returncode == 0:
            result["victoria_park_history_s"] = timed_shot(park, folder / "vp.png", "--view", "History")
            result["victoria_park_layout_s"] = timed_shot(park, folder / "vp-all.png")
        else:
            result["victoria_park"] = made.stderr.strip()
    if args.json:
        print(json.dumps(result))
        return
    print(f"course, History alone:    {shown(result['course_history_s'])} (median of {args.repeat}; goal at most 2.5)")
    print(f"course, the whole layout: {shown(result['course_layout_s'])}")
    if "victoria_park_history_s" in result:
        print(f"Victoria Park, last step, History alone: {shown(result['victoria_park_history_s'])} (goal within 30)")
        print(f"Victoria Park, last step, the whole layout: {shown(result['victoria_park_layout_s'])}")
    else:
        print(f"Victoria Park skipped: {result['victoria_park']}")


if __name__ == "__main__":
    main()
