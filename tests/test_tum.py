"""TUM trajectories for evo: quaternions derived by hand, every row against the filter's own run,
the truth and the controls integrated here, evo's APE against the pose error computed here, and
the options of play, eval and export-tum."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import BUNDLED_DATA, slamviz
from inprocess import one_line_error, run_cli, strict_json

from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.records import Measurement
from slamviz.core.run import run_steps
from slamviz.dataset import load
from slamviz.sinks.tum import quaternions

EVO_APE = Path(sys.executable).parent / "evo_ape"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    """A simulated loop as a slamviz log: true poses at every step."""
    path = tmp_path_factory.mktemp("sim") / "loop.log"
    result = slamviz("simulate", "loop", "--format", "log", "--steps", "20", "-o", str(path))
    assert result.returncode == 0, result.stderr
    return path


def read_tum(path: Path) -> tuple[list[int], np.ndarray]:
    """(t, rows (n, 7)) of a TUM file, its comment line checked."""
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# slamviz ")
    table = np.array([[float(v) for v in line.split()] for line in lines[1:]])
    assert table.shape[1] == 8
    assert np.all(table[:, 0] == np.round(table[:, 0]))
    return [int(t) for t in table[:, 0]], table[:, 1:]


def filtered(path: Path) -> tuple[list[int], list[int], np.ndarray]:
    """(update steps with step 0, every step, the pose after each step) of the reference filter."""
    data = load(path)
    poses = np.array([step.posterior.mean for step in run_steps(filter_for(data, FilterConfig()), data)])
    updates = [0] + [i + 1 for i, r in enumerate(data.records) if isinstance(r, Measurement)]
    return updates, list(range(len(poses))), poses


def dead_reckoned(path: Path) -> np.ndarray:
    """The course's controls integrated here, x += d cos(theta), y += d sin(theta), theta += alpha,
    the pose at every step."""
    data = load(path)
    pose = [0.0, 0.0, 0.0]
    out = [list(pose)]
    for record in data.records:
        if not isinstance(record, Measurement):
            x, y, theta = pose
            pose = [x + record.d * math.cos(theta), y + record.d * math.sin(theta), theta + record.alpha]
        out.append(list(pose))
    return np.array(out)


def test_the_quaternion_of_a_heading_is_the_half_angle_about_z_scalar_last():
    h = math.sqrt(0.5)
    theta = [0.0, math.pi / 2, -math.pi / 2, 3 * math.pi / 2, math.pi, 2 * math.pi + 0.5]
    expected = [
        [0, 0, 0, 1],
        [0, 0, h, h],
        [0, 0, -h, h],
        [0, 0, -h, h],  # 3 pi / 2 is -pi / 2: wrapped, so that qw >= 0
        [0, 0, -1, 0],  # pi wraps to -pi
        [0, 0, math.sin(0.25), math.cos(0.25)],
    ]
    np.testing.assert_allclose(quaternions(np.array(theta)), expected, atol=1e-15)


def test_export_tum_writes_the_estimate_after_each_update_beside_the_truth_and_dead_reckoning(simulated, tmp_path):
    result = slamviz("export-tum", str(simulated), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["dead_reckoning.tum", "estimate.tum", "truth.tum"]
    updates, _, poses = filtered(simulated)
    truth = load(simulated).truth.poses
    for name, expected in [("estimate", poses), ("truth", truth), ("dead_reckoning", dead_reckoned(simulated))]:
        t, rows = read_tum(tmp_path / "out" / f"{name}.tum")
        assert t == updates, name
        np.testing.assert_allclose(rows[:, :2], expected[updates, :2], rtol=0, atol=1e-12, err_msg=name)
        assert np.all(rows[:, 2:5] == 0) and np.all(rows[:, 6] >= 0)
        heading = 2 * np.arctan2(rows[:, 5], rows[:, 6])  # qz = sin(theta/2), qw = cos(theta/2)
        np.testing.assert_allclose(np.angle(np.exp(1j * (heading - expected[updates, 2]))), 0, atol=1e-12)


def test_every_step_takes_the_predicts_too_and_eval_writes_the_same(simulated, tmp_path, capsys):
    code, out, err = run_cli(capsys, "eval", simulated, "--json", "--tum-out", tmp_path / "eval", "--tum-every-step")
    assert code == 0, err
    strict_json(out)  # stdout is the JSON alone; the files are said on stderr
    assert err == f"slamviz: wrote {', '.join(str(tmp_path / 'eval' / n) for n in ('estimate.tum', 'truth.tum', 'dead_reckoning.tum'))}\n"
    _, every, poses = filtered(simulated)
    t, rows = read_tum(tmp_path / "eval" / "estimate.tum")
    assert t == every
    np.testing.assert_allclose(rows[:, :2], poses[:, :2], rtol=0, atol=1e-12)
    t, rows = read_tum(tmp_path / "eval" / "truth.tum")
    np.testing.assert_allclose(rows[:, :2], load(simulated).truth.poses[:, :2], rtol=0, atol=1e-12)


def test_play_writes_the_files_export_tum_writes(simulated, tmp_path):
    result = slamviz("play", str(simulated), "--save", str(tmp_path / "run.rrd"), "--tum-out", str(tmp_path / "play"))
    assert result.returncode == 0, result.stderr
    assert slamviz("export-tum", str(simulated), "-o", str(tmp_path / "export")).returncode == 0
    for name in ("estimate.tum", "truth.tum", "dead_reckoning.tum"):
        assert (tmp_path / "play" / name).read_text() == (tmp_path / "export" / name).read_text()


def test_data_without_true_poses_give_no_truth_file(tmp_path, capsys):
    code, _, err = run_cli(capsys, "export-tum", BUNDLED_DATA, "-o", tmp_path)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dead_reckoning.tum", "estimate.tum"]
    t, _ = read_tum(tmp_path / "estimate.tum")
    assert t == filtered(BUNDLED_DATA)[0]


def test_an_output_that_cannot_be_a_folder_is_one_line_before_any_work(tmp_path, capsys):
    (tmp_path / "taken").write_text("a file")
    line = one_line_error(*run_cli(capsys, "export-tum", BUNDLED_DATA, "-o", tmp_path / "taken" / "out"))
    assert line == f"slamviz: {tmp_path / 'taken' / 'out'}: cannot write there: Not a directory; nothing written"
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    one_line_error(*run_cli(capsys, "eval", tmp_path / "bad.txt", "--tum-out", tmp_path / "never"), "bad.txt:1")
    assert not (tmp_path / "never").exists()


def test_a_student_filter_takes_no_tum_out(tmp_path, capsys):
    args = ("play", BUNDLED_DATA, "--filter", "student.py", "--tum-out", tmp_path / "out", "--save", tmp_path / "x.rrd")
    one_line_error(*run_cli(capsys, *args), "--tum-out writes the reference filter's trajectories")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not EVO_APE.exists(), reason="evo (GPL, in the test extra only) is not installed")
def test_evo_ape_reports_the_rmse_of_the_position_error_computed_here(simulated, tmp_path):
    assert slamviz("export-tum", str(simulated), "-o", str(tmp_path)).returncode == 0
    env = {**os.environ, "MPLBACKEND": "Agg", "HOME": str(tmp_path)}  # headless; evo's settings kept here
    result = subprocess.run(
        [str(EVO_APE), "tum", "truth.tum", "estimate.tum", "--save_results", "ape.zip"],
        capture_output=True, text=True, cwd=tmp_path, env=env, check=False,
    )
    assert result.returncode == 0, result.stderr
    with zipfile.ZipFile(tmp_path / "ape.zip") as results:
        stats = json.loads(results.read("stats.json"))
    updates, _, poses = filtered(simulated)
    e = poses[updates, :2] - load(simulated).truth.poses[updates, :2]
    rmse = math.sqrt(np.mean(np.sum(e**2, axis=1)))
    assert rmse > 0.05  # a noisy run, so the comparison means something
    assert abs(stats["rmse"] - rmse) < 1e-6
    assert abs(stats["max"] - np.max(np.hypot(e[:, 0], e[:, 1]))) < 1e-6


def test_evo_is_no_dependency_of_the_package():
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    assert not any(d.startswith("evo") for d in project["dependencies"])
    assert any(d.startswith("evo") for d in project["optional-dependencies"]["test"])
