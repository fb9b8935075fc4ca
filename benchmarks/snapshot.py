"""How long ``slamviz snapshot`` takes, end to end (the command as a user runs it: the viewer's
start, the load, the paused time, the capture once two in a row agree), on the course run and on
Victoria Park at its last step.

    python benchmarks/snapshot.py [--repeat 3] [--no-victoria-park] [--load 2] [--json]

With ``--load N`` (default 2), the course's History shot again beside N busy processes.

Goals: the course recording's shot in at most 2.5 s; Victoria Park's last step within 30 s
(skipped without gtsam's datasets: pip install 'slamviz[datasets]').
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from busy import benchmark_parser, busy

ROOT = Path(__file__).resolve().parent.parent


def slamviz(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slamviz", *args], capture_output=True, text=True)


def timed_shot(recording: Path, out: Path, *args: str) -> float | str:
    """The shot's seconds, or what it failed with."""
    start = time.perf_counter()
    result = slamviz("snapshot", str(recording), "-o", str(out), *args)
    seconds = time.perf_counter() - start
    return seconds if result.returncode == 0 else f"failed after {seconds:.1f} s: {result.stderr.strip()}"


def median_shot(recording: Path, out: Path, repeat: int, *args: str) -> float | str:
    """The median of ``repeat`` shots, or the first failure."""
    times = [timed_shot(recording, out, *args) for _ in range(repeat)]
    done = [t for t in times if isinstance(t, float)]
    return statistics.median(done) if len(done) == len(times) else next(t for t in times if isinstance(t, str))


def shown(value: float | str) -> str:
    return f"{value:.2f} s" if isinstance(value, float) else value


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-victoria-park", action="store_true", help="the course run alone")
    args = parser.parse_args()
    result: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        course = folder / "course.rrd"
        data = ROOT / "data"
        slamviz("play", str(data / "data.txt"), "--truth", str(data / "truth.txt"), "--save", str(course))
        for name, view in (("course_history_s", ["--view", "History"]), ("course_layout_s", [])):
            result[name] = median_shot(course, folder / "shot.png", args.repeat, *view)
        if args.load:
            with busy(args.load):
                result[f"load {args.load}"] = {
                    "course_history_s": median_shot(course, folder / "shot.png", args.repeat, "--view", "History")
                }
        park = folder / "vp.rrd"
        made = slamviz("play", "victoria-park", "--save", str(park)) if not args.no_victoria_park else None
        if made is None:
            result["victoria_park"] = "not asked for (--no-victoria-park)"
        elif made.returncode == 0:
            result["victoria_park_history_s"] = timed_shot(park, folder / "vp.png", "--view", "History")
            result["victoria_park_layout_s"] = timed_shot(park, folder / "vp-all.png")
        else:
            result["victoria_park"] = made.stderr.strip()
    if args.json:
        print(json.dumps(result))
        return
    print(f"course, History alone:    {shown(result['course_history_s'])} (median of {args.repeat}; goal at most 2.5)")
    print(f"course, the whole layout: {shown(result['course_layout_s'])}")
    if args.load:
        print(f"course, History alone, under a load of {args.load}: {shown(result[f'load {args.load}']['course_history_s'])}")
    if "victoria_park_history_s" in result:
        print(f"Victoria Park, last step, History alone: {shown(result['victoria_park_history_s'])} (goal within 30)")
        print(f"Victoria Park, last step, the whole layout: {shown(result['victoria_park_layout_s'])}")
    else:
        print(f"Victoria Park skipped: {result['victoria_park']}")


if __name__ == "__main__":
    main()
