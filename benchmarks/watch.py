"""Save-to-viewer latency of ``play --watch``, as a student meets it: the course data, a file saved,
the new try's whole recording in a viewer.

The benchmark starts a headless Rerun viewer (its gRPC server is the sink, ``ViewerClient.spawn``)
and ``slamviz play data.txt --watch --connect`` beside it, in a folder of copies. Each save
rewrites a watched file; its latency runs from the write to the moment the viewer holds a new
recording whose ``step`` timeline reaches the run's last step (the filter, the recording and the
send, and the viewer's ingestion, all in it).

  student_s    --filter student_ekf.py: each save toggles a bug in predict (the run and the verdict change)
  config_s     --config sigmas.toml (the reference filter): each save changes sigma_r
  median, max  over the saves; goal: max at most 1 s
The same again with ``--load N`` busy processes beside both.

    python benchmarks/watch.py [--saves 10] [--load 2] [--json]
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from busy import benchmark_parser, idle_and_loaded
from rerun.experimental import ViewerClient

from slamviz.sinks.rerun.output import rerun_binary

ROOT = Path(__file__).resolve().parents[1]
STUDENT = ROOT / "examples" / "student_ekf.py"
LAST_STEP = 58  # the bundled course data: 59 steps, 0 to 58
WAIT_S = 30.0
BUG = ("c, s = np.cos(theta), np.sin(theta)", "c, s = 1.01 * np.cos(theta), np.sin(theta)")  # a wrong predict, and back


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def complete(viewer: ViewerClient) -> int:
    """How many recordings in the viewer reach the last step."""
    return sum(any(t.name == "step" and t.end == LAST_STEP for t in r.timelines) for r in viewer.get_state().recordings)


def arrival(viewer: ViewerClient, seen: int) -> float:
    """Wait until a recording beyond ``seen`` is complete; the monotonic time it was seen."""
    deadline = time.monotonic() + WAIT_S
    while complete(viewer) <= seen:
        if time.monotonic() > deadline:
            raise SystemExit(f"no new recording reached the viewer within {WAIT_S} s")
        time.sleep(0.005)
    return time.monotonic()


def latencies(folder: Path, saves: int, watched: str, extra: list[str], edits: list[str]) -> list[float]:
    """Start a viewer and ``play --watch``; save ``watched`` with each of ``edits`` in turn."""
    port = free_port()
    viewer = ViewerClient.spawn(headless=True, port=port, executable_path=rerun_binary(), hide_welcome_screen=True)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    watcher = subprocess.Popen([sys.executable, "-m", "slamviz", "play", "data.txt", *extra, "--watch", "--connect",
                                "--url", url], cwd=folder, stdout=subprocess.DEVNULL)
    try:
        arrival(viewer, 0)
        out = []
        for i in range(saves):
            time.sleep(0.3)  # a student reads between saves
            began = time.monotonic()
            (folder / watched).write_text(edits[i % len(edits)])
            out.append(arrival(viewer, i + 1) - began)
        return out
    finally:
        watcher.terminate()
        watcher.wait()
        viewer.quit()


def measure(saves: int) -> dict:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        shutil.copy(ROOT / "data" / "data.txt", folder)
        shutil.copy(STUDENT, folder)
        source = STUDENT.read_text()
        assert BUG[0] in source, "the bug to toggle is not in the example student"
        student = latencies(folder, saves, "student_ekf.py", ["--filter", "student_ekf.py"],
                            [source.replace(BUG[0], BUG[1], 1), source])
        (folder / "sigmas.toml").write_text("sigma_r = 0.08\n")
        config = latencies(folder, saves, "sigmas.toml", ["--config", "sigmas.toml"],
                           [f"sigma_r = {r}\n" for r in (0.2, 0.05, 0.08)])
    return {name: {"median": statistics.median(values), "max": max(values)}
            for name, values in (("student_s", student), ("config_s", config))}


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--saves", type=int, default=10, help="saves per measure (default 10)")
    args = parser.parse_args()
    os.environ.setdefault("RUST_LOG", "error")
    result = idle_and_loaded(lambda: measure(args.saves), args.load)
    if args.json:
        print(json.dumps(result))
        return
    print(f"save-to-viewer latency (s), {args.saves} saves each; goal: max at most 1 s")
    for state, rows in result.items():
        for what, figures in rows.items():
            print(f"  {state:8s} {what:10s} median {figures['median']:.3f}  max {figures['max']:.3f}")


if __name__ == "__main__":
    main()
