"""``slamviz play``: the recording read back entity by entity and compared with the engine."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rrd
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, slamviz

from slamviz.core.evaluation import landmark_errors
from slamviz.core.filters import EkfSlam
from slamviz.core.records import Control
from slamviz.core.run import run_steps
from slamviz.dataset import parse_course, parse_truth

SIGMA = 2.0  # not the default, so the test sees the option work
ENTITIES = {
    "/world/robot/trajectory", "/world/robot/pose", "/world/robot/pose/heading",
    "/world/robot/covariance/predicted", "/world/robot/covariance/updated",
    "/world/landmarks/estimates", "/world/landmarks/covariance/current", "/world/landmarks/truth",
    "/world/measurements", "/covariance/P", "/covariance/correlation",
    "/metrics/pose_sigma", "/metrics/landmark_variance", "/metrics/nis", "/evaluation", "/log",
}


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("play") / "out.rrd"
    result = slamviz(
        "play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--save", str(out),
        "--ellipse-sigma", str(SIGMA),
    )
    assert result.returncode == 0, result.stderr
    assert f"wrote {out}" in result.stdout
    return out


@pytest.fixture(scope="module")
def engine_states():
    """(kind, x, P) after every step of the same run, computed here without the recorder."""
    engine = EkfSlam()
    return [
        (step.kind, engine.x.copy(), engine.P.copy())
        for step in run_steps(engine, parse_course(BUNDLED_DATA))
    ]


def steps_of(recording: Path, entity: str) -> list[int]:
    """The steps ``entity`` has rows at (its static rows, as a series' name, left out)."""
    return [step for step, _ in rrd.rows(recording, entity) if step is not None]


def is_magenta(c): return c[0] > 200 and c[2] > 200 and c[1] < 150
def is_blue(c): return c[2] > 200 and c[0] < 150
def is_red(c): return c[0] > 200 and c[1] < 150 and c[2] < 150
def is_green(c): return c[1] > 200 and c[0] < 150 and c[2] < 150


def test_every_documented_entity_is_recorded(recording):
    assert ENTITIES <= rrd.entities(recording)


def test_recording_verifies(recording):
    result = rrd.verify(recording)
    assert result.returncode == 0 and "1 file verified without error" in result.stderr


def test_the_layout_shown_is_bounded_by_the_estimate_and_the_truth(recording, engine_states):
    """The layout sent at the end holds every estimated pose and landmark and the truth (the one
    stored at the start could only follow the dead-reckoned path)."""
    history = rrd.view_bounds(recording)["History (all past steps)"]
    x = engine_states[-1][1]
    poses = np.array([state[1][:2] for state in engine_states])
    points = np.vstack([poses, x[3:].reshape(-1, 2), parse_truth(str(BUNDLED_TRUTH), 6).positions(range(6))])
    (x0, x1), (y0, y1) = history["x_range"], history["y_range"]
    assert (x0 < points[:, 0]).all() and (points[:, 0] < x1).all()
    assert (y0 < -points[:, 1]).all() and (-points[:, 1] < y1).all()  # the views are y-up: their y is -y
    assert len(rrd.blueprint_stores(recording)) == 2 and history != rrd.view_bounds(recording, 0)["History (all past steps)"]


def test_the_grid_numbers_sit_inside_the_bounds_shown(recording):
    """Both rows of numbers (x along the bottom, y along the left) lie inside the bounds the
    layout shows: on the bounds' edge the viewer clips them."""
    history = rrd.view_bounds(recording)["History (all past steps)"]
    (x0, x1), (y0, y1) = history["x_range"], history["y_range"]
    numbers = [row for step, row in rrd.rows(recording, "world/grid/numbers") if step is None][-1]
    where = np.array(numbers["Points2D:positions"])
    assert (x0 < where[:, 0]).all() and (where[:, 0] < x1).all()
    assert (y0 < -where[:, 1]).all() and (-where[:, 1] < y1).all()  # y-up views
    in_a_row, in_a_column = Counter(where[:, 1]).most_common(1)[0][1], Counter(where[:, 0]).most_common(1)[0][1]
    assert in_a_row >= 3 and in_a_column >= 3 and in_a_row + in_a_column == len(where)
    assert all(label.endswith(" m") for label in numbers["Points2D:labels"])
    # No number in the corner where the rows meet: the x numbers start right of the y numbers'
    # column, the y numbers above the x numbers' row (an x "-5 m" once sat on a y "-5 m").
    bottom, left = Counter(where[:, 1]).most_common(1)[0][0], Counter(where[:, 0]).most_common(1)[0][0]
    x_numbers, y_numbers = where[where[:, 1] == bottom][:, 0], where[where[:, 0] == left][:, 1]
    view_x0, view_y0 = x0, -y1  # the bounds shown, which the numbers were set in (y-up: the view's y range is -y's)
    inset_x, inset_y = left - view_x0, bottom - view_y0
    assert x_numbers.min() >= view_x0 + 2 * inset_x - 1e-9 and y_numbers.min() >= view_y0 + 2 * inset_y - 1e-9


def test_a_blueprint_is_stored(recording):
    views = rrd.blueprint_views(recording)
    assert views["History (all past steps)"] == "2D" and views["Current step"] == "2D"
    assert views["P"] == "2D" and views["Correlation"] == "2D"  # drawn: names, block lines, colour bars
    assert views["P (values)"] == "Tensor"
    assert views["Evaluation"] == "TextDocument" and "TimeSeries" in views.values()


def image(row: dict) -> np.ndarray:
    """An RGB Image row as an (h, w, 3) array."""
    shape = row["Image:format"][0]
    return np.array(row["Image:buffer"][0], dtype=np.uint8).reshape(shape["height"], shape["width"], 3)


def test_the_drawn_P_is_its_entries_on_a_signed_log_scale_with_names_and_numbers(recording, engine_states):
    """Each cell's colour, derived here from P alone: u = sign(v) log(1 + |v|/t) / log(1 + m/t),
    m = max |P|, t = m 1e-4, then linear from cyan (-1) through dark grey (0) to yellow (+1)."""
    P = engine_states[-1][2]
    m = np.abs(P).max()
    t = m * 1e-4
    u = np.sign(P) * np.log1p(np.abs(P) / t) / np.log1p(m / t)
    anchors = np.array([[0, 190, 255], [38, 38, 38], [255, 220, 0]], dtype=float)
    expected = np.stack([np.interp(u, [-1, 0, 1], anchors[:, c]) for c in range(3)], axis=-1)
    cells = [r for step, r in rrd.rows(recording, "heatmaps/P/cells") if step == len(engine_states) - 1 and "Image:buffer" in r]
    np.testing.assert_allclose(image(cells[0]), expected, atol=1.0)  # rounding to uint8
    names = rrd.latest_at(recording, "heatmaps/P/rows", len(engine_states) - 1, "Points2D:labels")
    assert names == ["x", "y", "θ", "L0", "L1", "L2", "L3", "L4", "L5"]
    (_, ticks), *_ = [r for r in rrd.rows(recording, "heatmaps/P/scale/ticks") if r[0] == len(engine_states) - 1]
    assert ticks["Points2D:labels"][0] == f"{m:.2g}" and ticks["Points2D:labels"][-1].startswith("P, step 58")
    (_, rho), *_ = [r for r in rrd.rows(recording, "heatmaps/correlation/cells") if r[0] == 58 and "Image:buffer" in r[1]]
    assert image(rho)[0, 0].tolist() == [255, 220, 0]  # rho_xx = 1: the top of a linear [-1, 1] scale


def test_a_heatmaps_names_and_colour_bar_are_logged_when_they_change_not_at_every_step(recording, engine_states):
    """The course maps all six landmarks at step 0: the names, block lines and colour bar are drawn
    once, and the viewer's latest-at shows them at every later step; the cells and the numbers
    (which follow P's largest entry) at every step."""
    for part, once in (("rows", [0]), ("columns", [0]), ("blocks", [0]), ("scale/bar", [0, 0])):  # the bar: place, image
        assert [s for s, _ in rrd.rows(recording, f"heatmaps/P/{part}")] == once, part
    cells = [s for s, r in rrd.rows(recording, "heatmaps/P/cells") if "Image:buffer" in r]
    ticks = [s for s, _ in rrd.rows(recording, "heatmaps/P/scale/ticks")]
    assert cells == ticks == list(range(len(engine_states)))


def test_pose_ellipses_are_logged_at_their_steps_in_their_colours(recording, engine_states):
    predicts = [i for i, (kind, _, _) in enumerate(engine_states) if kind == "predict"]
    updates = [i for i, (kind, _, _) in enumerate(engine_states) if kind in ("init", "update")]
    predicted = rrd.rows(recording, "world/robot/covariance/predicted")
    updated = rrd.rows(recording, "world/robot/covariance/updated")
    assert [s for s, _ in predicted] == predicts
    assert [s for s, _ in updated] == updates and updates[0] == 0
    assert all(is_magenta(rrd.rgba(row["LineStrips2D:colors"][0])) for _, row in predicted)
    assert all(is_blue(rrd.rgba(row["LineStrips2D:colors"][0])) for _, row in updated)


def test_landmark_ellipses_are_red_at_initialisation_then_green(recording, engine_states):
    rows = rrd.rows(recording, "world/landmarks/covariance/current")
    expected = [i for i, (kind, _, _) in enumerate(engine_states) if kind in ("init", "update")]
    assert [s for s, _ in rows] == expected
    first, *later = rows
    assert len(first[1]["LineStrips2D:colors"]) == 6
    assert all(is_red(rrd.rgba(c)) for c in first[1]["LineStrips2D:colors"])
    for _, row in later:
        assert all(is_green(rrd.rgba(c)) for c in row["LineStrips2D:colors"])


def test_history_holds_every_landmark_ellipse_set_of_the_course(recording):
    """The course's 30 sets are well within History's point budget: History's are the current ones."""
    current = rrd.rows(recording, "world/landmarks/covariance/current")
    history = rrd.rows(recording, "world/landmarks/covariance/history")
    assert [s for s, _ in history] == [s for s, _ in current]
    for (_, mine), (_, theirs) in zip(history, current):
        np.testing.assert_array_equal(np.concatenate(rrd.strips(mine)), np.concatenate(rrd.strips(theirs)))


def test_history_takes_every_nth_landmark_ellipse_set_and_the_last(tmp_path):
    import rerun as rr

    from slamviz.core.filters import FilterConfig, filter_for
    from slamviz.sinks import run_filter
    from slamviz.sinks.rerun.recorder import Recorder

    out = tmp_path / "thinned.rrd"
    dataset, config = parse_course(BUNDLED_DATA), FilterConfig()
    engine = filter_for(dataset, config)
    rec = rr.RecordingStream("slamviz-test")
    rec.save(str(out))
    run_filter(engine, dataset, [Recorder(rec, engine.models, config, landmark_history_every=4)])
    rec.disconnect()  # closes the file and writes its footer
    current = steps_of(out, "world/landmarks/covariance/current")
    assert len(current) == 30  # step 0 and the 29 updates
    assert steps_of(out, "world/landmarks/covariance/history") == [*current[::4], current[-1]]


@pytest.mark.parametrize("step", [0, 1, 2, 31, 58])
def test_ellipses_are_the_n_sigma_contours_of_the_engine_covariance(recording, engine_states, step):
    kind, x, P = engine_states[step]
    entity = "world/robot/covariance/" + ("predicted" if kind == "predict" else "updated")
    (row,) = [r for s, r in rrd.rows(recording, entity) if s == step]
    (ellipse,) = rrd.strips(row)
    blocks = [(x[:2], P[:2, :2], ellipse)]
    if kind != "predict":
        (lm_row,) = [r for s, r in rrd.rows(recording, "world/landmarks/covariance/current") if s == step]
        for j, strip in enumerate(rrd.strips(lm_row)):
            s = 3 + 2 * j
            blocks.append((x[s : s + 2], P[s : s + 2, s : s + 2], strip))
    for mean, cov, points in blocks:
        e = points - mean
        # Every point lies on (p - m)^T C^-1 (p - m) = n^2 ...
        mahalanobis_sq = np.einsum("ij,jk,ik->i", e, np.linalg.inv(cov), e)
        np.testing.assert_allclose(mahalanobis_sq, SIGMA**2, rtol=1e-4)  # float32 storage
        # ... and the contour is whole: it reaches n sqrt(lambda_max) along the major axis.
        reach = np.linalg.norm(e, axis=1).max()
        assert reach == pytest.approx(SIGMA * np.sqrt(np.linalg.eigvalsh(cov).max()), rel=2e-3)
        np.testing.assert_allclose(points[0], points[-1])  # closed


def test_final_P_and_trajectory_equal_the_engine(recording, engine_states):
    last_step, last = rrd.rows(recording, "covariance/P")[-1]
    assert last_step == len(engine_states) - 1
    np.testing.assert_allclose(rrd.tensor(last), engine_states[-1][2], rtol=1e-6, atol=1e-7)
    _, correlation = rrd.rows(recording, "covariance/correlation")[-1]
    P = engine_states[-1][2]
    sigma = np.sqrt(np.diag(P))
    np.testing.assert_allclose(rrd.tensor(correlation), P / np.outer(sigma, sigma), atol=1e-6)
    segments = [rrd.strips(row)[0] for _, row in rrd.rows(recording, "world/robot/trajectory")]
    assert all(len(s) == 2 for s in segments)  # one segment per step, not the whole path again
    path = [segments[0][0]] + [s[1] for s in segments]  # each starts where the previous ended
    np.testing.assert_allclose([s[0] for s in segments[1:]], [s[1] for s in segments[:-1]])
    np.testing.assert_allclose(path[1:], [x[:2] for _, x, _ in engine_states], atol=1e-5)
    _, estimates = rrd.rows(recording, "world/landmarks/estimates")[-1]
    np.testing.assert_allclose(
        estimates["Points2D:positions"], engine_states[-1][1][3:].reshape(-1, 2), atol=1e-5
    )
    _, names = rrd.rows(recording, "world/landmarks/names")[-1]
    assert names["Points2D:labels"] == [f"L{j}" for j in range(6)]
    offset = np.abs(np.array(names["Points2D:positions"]) - estimates["Points2D:positions"])
    sides = 3.0 * np.sqrt(np.diag(P)[3:].reshape(-1, 2))  # each 3-sigma ellipse's bounding box, half sides
    assert ((offset[:, 0] > sides[:, 0]) | (offset[:, 1] > sides[:, 1])).all()  # beside each ellipse, not on it


def test_truth_is_static_and_equals_the_truth_file(recording):
    assert "/world/landmarks/truth" in rrd.static_entities(recording)
    ((step, row),) = rrd.rows(recording, "world/landmarks/truth")
    assert step is None
    np.testing.assert_allclose(
        row["Points2D:positions"], parse_truth(str(BUNDLED_TRUTH), 6).positions(range(6))
    )


def test_measurements_and_nis_only_at_update_steps(recording, engine_states):
    updates = [i for i, (kind, _, _) in enumerate(engine_states) if kind == "update"]
    assert steps_of(recording, "world/measurements") == updates
    assert steps_of(recording, "metrics/nis") == updates
    for _, row in rrd.rows(recording, "world/measurements"):
        assert len(rrd.strips(row)) == 6
    temporal = [(s, row) for s, row in rrd.rows(recording, "metrics/pose_sigma") if s is not None]
    assert [s for s, _ in temporal] == list(range(len(engine_states)))
    step, sigmas = temporal[5]
    np.testing.assert_allclose(sigmas["Scalars:scalars"], np.sqrt(np.diag(engine_states[5][2])[:2]))  # metres
    (_, theta), *_ = [r for r in rrd.rows(recording, "metrics/pose_sigma_theta") if r[0] == 5]
    np.testing.assert_allclose(theta["Scalars:scalars"], np.degrees(np.sqrt(engine_states[5][2][2, 2])))  # its own plot


def test_timelines_step_and_t(recording, engine_states):
    rows = sorted(rrd.timeline_values(recording, "log", ("step", "t")))
    kinds = [kind for kind, _, _ in engine_states]
    expected_t = np.cumsum([kind == "update" for kind in kinds]).tolist()
    assert rows == list(zip(range(len(kinds)), expected_t))


def test_log_lines_name_step_kind_and_source_line(recording):
    data = parse_course(BUNDLED_DATA)
    rows = rrd.rows(recording, "log")
    assert len(rows) == len(data.records) + 1
    for step, row in rows[1:]:
        record = data.records[step - 1]
        kind = "predict" if isinstance(record, Control) else "update"
        assert row["TextLog:text"][0].startswith(f"step {step} {kind} (line {record.line}):")


def test_evaluation_document_holds_the_error_table(recording):
    ((step, row),) = rrd.rows(recording, "evaluation")
    assert step is None
    text = row["TextDocument:text"][0]
    engine = EkfSlam()
    for _ in run_steps(engine, parse_course(BUNDLED_DATA)):
        pass
    errors = landmark_errors(engine, parse_truth(str(BUNDLED_TRUTH), 6))
    for j in range(6):
        assert f"| {errors.euclidean[j]:.4f} | {errors.mahalanobis[j]:.4f} |" in text


def test_no_sink_and_no_display_writes_the_default_recording(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = slamviz("play", str(BUNDLED_DATA), cwd=tmp_path, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    written = tmp_path / "recordings" / "data.rrd"
    assert f"wrote {Path('recordings') / 'data.rrd'}" in result.stdout
    assert rrd.verify(written).returncode == 0
    assert len(rrd.rows(written, "covariance/P")) == 59


def test_bad_input_writes_nothing_and_keeps_an_existing_file(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3 4\n3 0\n1 2 3 x\n")
    out = tmp_path / "out.rrd"
    out.write_bytes(b"precious")
    result = slamviz("play", str(bad), "--save", str(out))
    assert result.returncode == 2
    assert result.stderr.strip() == f"slamviz: {bad}:3: expected numbers, found 'x' (field 4)"
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.txt", "out.rrd"]


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_a_signal_mid_run_leaves_an_existing_file_byte_identical(tmp_path, signum, code):
    """SIGHUP too (the terminal closed): it killed the run silently and left its temporary file."""
    long_file = tmp_path / "long.txt"
    lines = BUNDLED_DATA.read_text().splitlines()
    long_file.write_text("\n".join([lines[0]] + lines[1:] * 200) + "\n")  # ~11600 records
    out = tmp_path / "out.rrd"
    out.write_bytes(b"an earlier recording")
    proc = subprocess.Popen(
        [sys.executable, "-m", "slamviz", "play", str(long_file), "--save", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".out.rrd.*.part.rrd")) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert list(tmp_path.glob(".out.rrd.*.part.rrd")), "the run never started writing"
        time.sleep(0.5)  # well into the run
        assert proc.poll() is None, "the run finished before it could be interrupted"
        proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    assert out.read_bytes() == b"an earlier recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.txt", "out.rrd"]


def test_a_sighup_under_nohup_leaves_the_run_going(tmp_path):
    """Started ignoring SIGHUP (``nohup``), the run keeps ignoring it and writes its recording."""
    out = tmp_path / "out.rrd"
    code = ("import os, signal, sys\n"
            "signal.signal(signal.SIGHUP, signal.SIG_IGN)\n"  # what nohup does before it starts the command
            "import slamviz.cli.play as play\n"
            "ran = play.record_run\n"
            "def hung_up(*a, **k):\n"
            "    os.kill(os.getpid(), signal.SIGHUP)\n"
            "    return ran(*a, **k)\n"
            "play.record_run = hung_up\n"
            "from slamviz.cli import main\n"
            f"sys.exit(main(['play', {str(BUNDLED_DATA)!r}, '--save', {str(out)!r}]))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert rrd.rows(out, "covariance/P")


def test_two_sinks_are_refused(tmp_path):
    result = slamviz("play", str(BUNDLED_DATA), "--save", str(tmp_path / "a.rrd"), "--stdout")
    assert result.returncode == 2
    assert "choose one sink" in result.stderr


def test_heavy_entities_follow_their_cadence(tmp_path):
    """--ellipses-every 3: all landmark ellipses at step 0, every 3rd update and the last step;
    --heatmap-every 10: the heatmaps every 10th step and at the last."""
    out = tmp_path / "sparse.rrd"
    result = slamviz("play", str(BUNDLED_DATA), "--save", str(out), "--ellipses-every", "3", "--heatmap-every", "10")
    assert result.returncode == 0, result.stderr
    records = parse_course(BUNDLED_DATA).records
    updates = [i + 1 for i, r in enumerate(records) if not isinstance(r, Control)]
    last = len(records)
    assert steps_of(out, "world/landmarks/covariance/current") == sorted({0, *updates[2::3], last})
    assert steps_of(out, "covariance/P") == sorted({*range(0, last + 1, 10), last})


def test_the_default_ellipse_cadence_keeps_big_runs_within_the_point_budget():
    from slamviz.core.records import Dataset, Measurement
    from slamviz.sinks.rerun.record import default_ellipses_every, default_landmark_history_every

    def dataset(k, updates):
        m = Measurement((), np.empty((0, 2)), 1)
        return Dataset("x", "isam", k, m, tuple([m] * updates))

    assert default_ellipses_every(dataset(6, 29)) == 1  # the course: every update
    # Victoria Park's size: 3331 updates x 151 landmarks x 25 points = 12.6 M points, / 2 M -> 7
    assert default_ellipses_every(dataset(151, 3331)) == 7
    # History's share: 476 sets of them x 151 x 25 = 1.8 M points, / 200 000 -> every 9th set
    assert default_landmark_history_every(dataset(151, 3331), 7) == 9
    assert default_landmark_history_every(dataset(6, 29), 1) == 1  # the course: 29 x 6 x 65 = 11 310 points


@pytest.mark.parametrize("bound", [["--max-landmarks", "1"], ["--forget-beyond", "8"]])
def test_play_records_a_run_whose_observed_landmarks_are_forgotten_in_the_same_update(tmp_path, bound):
    out = tmp_path / "f.rrd"
    done = slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), *bound,
                   "--save", str(out))
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert "59 records processed" in done.stdout and out.stat().st_size > 0
    kept = json.loads(slamviz("eval", str(BUNDLED_DATA), *bound, "--json").stdout)
    assert len(kept["landmark_ids"]) >= 1  # a bound of 1 keeps one landmark, not int(0.9 * 1) = 0


def test_nis_beyond_the_axis_is_marked_at_each_step_it_happens(tmp_path):
    """NIS per dof is drawn on [0, 4]; a step above it gets a mark at the top edge, no other step does."""
    out = tmp_path / "tight.rrd"
    assert slamviz("play", str(BUNDLED_DATA), "--sigma-beta", "0.003", "--save", str(out)).returncode == 0
    nis = {step: row["Scalars:scalars"][0] for step, row in rrd.rows(out, "metrics/nis") if step is not None}
    marks = {step for step, row in rrd.rows(out, "metrics/nis/beyond") if step is not None}
    beyond = {step for step, value in nis.items() if value > 4.0}
    assert beyond and marks == beyond
    assert all(row["Scalars:scalars"][0] < 4.0 for step, row in rrd.rows(out, "metrics/nis/beyond") if step is not None)


def test_updated_pose_ellipses_are_drawn_over_the_predicted_ones(recording):
    """With a small motion noise the two coincide: magenta drawn last hid every blue ellipse."""
    order = {kind: {tuple(row.get("LineStrips2D:draw_order") or []) for _, row in
                    rrd.rows(recording, f"world/robot/covariance/{kind}")} for kind in ("predicted", "updated")}
    (predicted,), (updated,) = order["predicted"], order["updated"]
    assert predicted and updated and updated[0] > predicted[0]


def test_the_sigma_plots_run_from_zero_in_the_layout_sent_at_the_end(recording):
    """Autoscaled from its smallest value (1.7 deg), a steady heading sigma looked wild."""
    assert "Heading sigma (deg)" not in rrd.plot_ranges(recording, 0)  # the start's layout cannot know the values
    refit = rrd.plot_ranges(recording)  # the one sent at the end, which the viewer shows
    for name, entity in (("Heading sigma (deg)", "metrics/pose_sigma_theta"), ("Pose sigma (m): x red, y blue", "metrics/pose_sigma")):
        top = max(v for _, row in rrd.rows(recording, entity) for v in row.get("Scalars:scalars") or [])
        low, high = refit[name]
        assert low == 0.0 and top <= high <= 1.1 * top


@pytest.mark.parametrize("bounds, every", [
    ([[-3.0, 15.0], [-3.0, 17.0]], 1),  # the course: "14 m" fits between two lines
    ([[-230.0, 290.0], [-170.0, 310.0]], 2),  # Victoria Park: "-150 m" does not, at 50 m lines
])
def test_the_x_grid_numbers_never_run_together(bounds, every):
    """At the narrowest a world view is drawn (VIEW_PX), neighbouring x numbers keep apart by the
    widest one's width and a gap; the y numbers, stacked, are all kept."""
    from slamviz.sinks.rerun.world import CHAR_PX, GAP_PX, VIEW_PX, grid_spacing, log_grid, span

    logged = {}
    log_grid(lambda path, archetype, **_: logged.setdefault(path, archetype), np.array(bounds))
    numbers = logged["world/grid/numbers"]
    where = np.array(numbers.positions.as_arrow_array().to_pylist())
    labels = numbers.labels.as_arrow_array().to_pylist()
    xs = np.sort(where[where[:, 1] == where[:, 1].min()][:, 0])
    step = grid_spacing(span(np.array(bounds)))
    assert len(xs) >= 3 and np.allclose(np.diff(xs), every * step)
    metres_per_px = (bounds[0][1] - bounds[0][0]) / VIEW_PX
    assert every * step / metres_per_px >= max(map(len, labels)) * CHAR_PX + GAP_PX
    assert (where[:, 0] == where[:, 0].min()).sum() >= 3  # the y column


def test_the_world_bounds_are_found_once_for_the_layout_and_the_recorder(monkeypatch):
    """Both ask for them (a pass over every record each); each caller gets its own copy, whatever
    the config holds."""
    from slamviz.core.filters import FilterConfig
    from slamviz.sinks.rerun import blueprint

    passes = []
    sightings = blueprint.sightings
    monkeypatch.setattr(blueprint, "sightings", lambda *args: passes.append(args) or sightings(*args))
    data, config = parse_course(BUNDLED_DATA), FilterConfig(initial_pose=np.zeros(3))  # an array: no hash
    first = blueprint.world_bounds(data, config)
    expected = first.copy()
    first[:] = 0.0
    np.testing.assert_array_equal(blueprint.world_bounds(data, config), expected)
    assert len(passes) == 1 and (expected[:, 1] > expected[:, 0]).all()
