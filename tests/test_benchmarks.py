"""Every benchmark's --json runs to the end on a tiny size and prints the figures its goals read.

These check that the scripts work (a benchmark that dies after its parts, as scale.py's --json
once did, reports nothing); the figures themselves are the benchmarks' business, not a test's.
"""

from __future__ import annotations

import ctypes.util
import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT

TINY = {
    "engine.py": ["--sizes", "10,100", "--repeats", "2", "--load", "1"],
    "recording.py": ["--landmarks", "30", "--controls", "10", "--pairs", "1", "--load", "1"],
    "scale.py": ["--sizes", "40,80", "--steps", "20", "--rates", "0.5", "--bounded", "300", "--record-trees", "40",
                 "--record-pairs", "1", "--load", "1"],
    "association.py": ["--steps", "15", "--no-victoria-park", "--load", "1"],
    "startup.py": ["--runs", "1", "--load", "1"],
    "snapshot.py": ["--repeat", "1", "--no-victoria-park", "--load", "0"],
    "threads.py": ["--sizes", "50,100", "--repeats", "2", "--load", "1"],
    "load.py": ["--runs", "1", "--steps", "15", "--load", "1"],
    "grading.py": ["--load", "0"],
    "plaza.py": ["--datasets", "plaza2", "--load", "1"],
    "bearing_only.py": ["--runs", "2", "--load", "1"],
    "jacobians.py": ["--runs", "2", "--steps", "40", "--no-victoria-park", "--load", "1"],
    "smoother.py": ["--no-victoria-park", "--load", "1"],
    "watch.py": ["--saves", "2", "--load", "1"],
}


def benchmark(name: str) -> dict:
    if name in ("plaza.py", "smoother.py"):
        pytest.importorskip("gtsam", reason="the Plaza data, the batch optimum and the smoother come with gtsam")
    if name == "watch.py" and ctypes.util.find_library("vulkan") is None:
        pytest.skip("watch.py's viewer renders headless: no Vulkan loader installed")
    # Its --load spinners at the lowest priority: they spin on what the suite's other tests leave.
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), *TINY[name], "--json"],
                          capture_output=True, text=True, timeout=600, cwd=ROOT, env={**os.environ, "BUSY_NICE": "19"})
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


def test_every_benchmark_is_covered():
    assert set(TINY) == {p.name for p in (ROOT / "benchmarks").glob("*.py") if p.name not in ("busy.py", "fingerprint.py")}


def test_fingerprints_tell_runs_apart_and_agree_where_the_math_does():
    """On the course data the compressed form's region holds every landmark, so it does exactly the
    full EKF's arithmetic: equal fingerprints; batch updates are other numbers."""
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "fingerprint.py"), str(ROOT / "data" / "data.txt")],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    hashes = {line.split()[1]: line.split()[2] for line in done.stdout.splitlines()}
    assert hashes["full/sequential"] == hashes["compressed/sequential"] != hashes["full/batch"]
    assert all(len(h) == 64 for h in hashes.values())


#: Over 20 s even at their tiny sizes (17-20 s for startup.py in the suite): a batch optimum solved, a
#: viewer rendering, 16 whole slamviz and Python processes timed one after another.
SLOW = {"smoother.py", "startup.py", "watch.py"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.slow] if n in SLOW else []) for n in sorted(TINY)])
def test_the_json_of(name):
    result = benchmark(name)
    if name == "engine.py":
        assert [r["landmarks"] for r in result["rows"]] == [10, 10, 100, 100]
        assert all(r["slamviz_ms"] > 0 and r["one_thread_ms"] > 0 and r["load_ms"] > 0 for r in result["rows"])
    elif name == "recording.py":
        assert result["idle"]["landmarks_mapped"] == 30 and result["load 1"]["ratio"] > 0
    elif name == "scale.py":
        assert [r["full"]["trees"] for r in result["sizes"]] == [40, 80]
        assert result["sizes"][0]["compressed"]["max_relative_difference"] < 1e-9
        assert result["bounded"]["landmarks_at_end"] <= 300 and result["recording"]["rrd_mib"] > 0
        assert result["load 1"]["speedup"] > 0
    elif name == "association.py":
        assert set(result["worlds"]["odometry, seed 16833"]) == {"nn", "jcbb"}
        assert 0 <= result["goal_world"]["worst_precision"] <= 1 and result["load 1"]["jcbb"]["over_idle"] > 0
    elif name == "startup.py":
        assert result["idle"]["play_ratio"] > 1 and result["load 1"]["eval_ratio"] > 1
    elif name == "grading.py":  # the corpus whole: its verdicts are the goal (no false FAIL, every bug named first)
        idle = result["idle"]
        assert idle["false_fails"] == {} and idle["misnamed"] == {}
        assert idle["table"]["correct"]["fail"] == 0 and idle["table"]["bug"]["pass"] == 0
        assert idle["students"] >= 15
    elif name == "snapshot.py":
        assert set(result) >= {"course_history_s", "course_layout_s", "victoria_park"}
    elif name == "threads.py":
        assert [r["rows"] for r in result["states"]["idle"]] == [50, 100] and "load 1" in result["states"]
    elif name == "plaza.py":
        row = result["rows"][0]
        assert row["dataset"] == "plaza2" and set(row["initialisations"]) == {"0", "1", "5", "6"}
        assert row["ekf_rms_truth"] > 0 and row["batch_rms_truth"] > 0 and row["ekf_s_load"] > 0
    elif name == "bearing_only.py":
        assert 0 <= result["bearing-only"]["in_band"] <= 1 and result["range-bearing"]["median_nees"] > 0
        assert result["range-bearing"]["mapped"] == 1 and 0 < result["bearing-only"]["mapped"] <= 1
        assert result["load 1"]["bearing_only_s"] > 0
    elif name == "jacobians.py":
        loop = result["studies"]["loop 40 steps, moderate noise, heading prior 0.02 rad"]
        assert list(loop) == ["current", "first-estimate", "observability-constrained", "ideal"]
        assert all(0 <= r["nees_in_band"] <= 1 and r["final_nees_per_dof"] > 0 for r in loop.values())
        assert set(result["ms_per_step"]) == {"idle", "load 1"}
    elif name == "smoother.py":
        course = result["course (bundled)"]
        assert course["ratio"] > 0 and course["from_optimum_m"] < 1e-4 and course["load 1"]["smoother_s"] > 0
    elif name == "watch.py":
        assert set(result) == {"idle", "load 1"}
        assert all(0 < f["median"] <= f["max"] for state in result.values() for f in state.values())
    elif name == "load.py":
        assert set(result["states"]) == {"1 thread", "default", "load 1"}
        assert set(result["load_over_one_thread"]) == {"course_eval_s", "step_ms", "jcbb_s"}
        assert 0 < result["states"]["default"]["precision"] <= 1
