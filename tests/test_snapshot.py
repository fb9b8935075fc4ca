"""``slamviz snapshot`` and ``slamviz figures``: real PNGs where a Vulkan driver exists, one clear
line where none does; the view names, layouts and figure plans checked without a viewer."""

from __future__ import annotations

import ctypes.util
import hashlib
import itertools
import os
import signal
import struct
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, slamviz

from slamviz.errors import SlamvizError
from slamviz.sinks.rerun import style
from slamviz.sinks.rerun.figures import layout, plan
from slamviz.sinks.rerun.snapshot import stems_of
from slamviz.sinks.rerun.viewer import ViewInfo, alone, check_whole, pick_view

needs_vulkan = pytest.mark.skipif(ctypes.util.find_library("vulkan") is None, reason="no Vulkan loader installed")


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("snap") / "run.rrd"
    assert slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--save", str(out)).returncode == 0
    return out


def png_pixels(path):
    """(width, height, distinct byte values in a sample of the image data) of an 8-bit PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    chunks, i = [], 8
    while i < len(data):
        length, kind = struct.unpack(">I4s", data[i : i + 8])
        if kind == b"IDAT":
            chunks.append(data[i + 8 : i + 8 + length])
        i += 12 + length
    raw = zlib.decompress(b"".join(chunks))
    return width, height, len(set(raw[::97]))


# -- without a viewer ------------------------------------------------------------------------------
VIEWS = [ViewInfo(str(i), name, kind, origin) for i, (name, kind, origin) in enumerate([
    ("P", "2D", "/heatmaps/P"), ("Pose sigma", "TimeSeries", "/metrics/pose_sigma"),
    ("NIS", "TimeSeries", "/metrics/nis"), ("Narration", "TextDocument", "/narration"),
    ("Log", "TextLog", "/log"), ("error x", "TimeSeries", "/metrics/error/x"),
    ("error y", "TimeSeries", "/metrics/error/y"), ("Evaluation", "TextDocument", "/evaluation"),
    ("P (values)", "Tensor", "/covariance/P"),
])]


def test_an_exact_name_wins_over_a_prefix_and_an_ambiguous_prefix_is_refused():
    assert pick_view(VIEWS, "p").name == "P"  # not "Pose sigma" or "P (values)"
    assert pick_view(VIEWS, "pose").name == "Pose sigma"
    assert pick_view(VIEWS, "NIS").name == "NIS"
    with pytest.raises(SlamvizError, match=r"--view 'n' is ambiguous: it names 'Narration', 'NIS'"):
        pick_view(VIEWS, "n")
    with pytest.raises(SlamvizError, match=r"no such view; the recording has error x, error y, Evaluation, Log, Narration, NIS, P, P \(values\)"):
        pick_view(VIEWS, "nope")


def stored_blueprint():
    """A blueprint as the viewer reads it: P and NIS in tabs, the pose errors in a named row."""
    view = lambda i: {"ViewBlueprint": {"display_name": VIEWS[i].name, "space_origin": VIEWS[i].origin}}  # noqa: E731
    return {
        "/viewport": {"ViewportBlueprint": {"root_container": "root"}},
        "/container/root": {"ContainerBlueprint": {"container_kind": "Vertical", "contents": ["/container/tabs", "/container/errors", "/view/7"]}},
        "/container/tabs": {"ContainerBlueprint": {"container_kind": "Tabs", "contents": [f"/view/{i}" for i in (0, 8, 1, 2, 3, 4)]}},
        "/container/errors": {"ContainerBlueprint": {"container_kind": "Horizontal", "display_name": "Pose errors",
                                                     "contents": ["/view/5", "/view/6"]}},
        **{f"/view/{i}": view(i) for i in range(9)},
        "/view/0/TensorScalarMapping": {"TensorScalarMapping": {"colormap": "CyanToYellow"}},
        "/time_panel": {"TimePanelBlueprint": {"timeline": "step", "state": "Collapsed"}},
    }


def test_a_container_with_one_child_is_followed():
    """The viewer gives a one-element contents list as the element itself: a sweep of one --param
    (a Tabs container holding one Grid) once made no figure of its runs."""
    blueprint = {
        "/viewport": {"ViewportBlueprint": {"root_container": "root"}},
        "/container/root": {"ContainerBlueprint": {"container_kind": "Tabs", "contents": "/container/grid"}},
        "/container/grid": {"ContainerBlueprint": {"container_kind": "Grid", "display_name": "Pose errors",
                                                   "contents": ["/view/5", "/view/6"]}},
    }
    assert [(name, [v.name for v in views]) for name, views in layout(blueprint, VIEWS)] == [
        ("Pose errors", ["error x", "error y"])]


def test_a_view_alone_keeps_its_settings_and_nothing_else():
    out = alone(stored_blueprint(), ["0", "2"], columns=2)
    assert out["/view/0/TensorScalarMapping"] == {"TensorScalarMapping": {"colormap": "CyanToYellow"}}
    assert "/view/1" not in out and "/container/tabs" not in out
    root = out[f"/container/{out['/viewport']['ViewportBlueprint']['root_container']}"]["ContainerBlueprint"]
    spacer, grid = root["contents"]
    assert out[spacer]["ViewBlueprint"]["class_identifier"] == "TextDocument"  # the strip that takes the notices
    assert out[grid]["ContainerBlueprint"]["contents"] == ["/view/0", "/view/2"]
    referenced = {c for k, v in out.items() if k.startswith("/container/") for c in v["ContainerBlueprint"]["contents"]}
    assert all(path in out for path in referenced)
    assert out["/time_panel"]["TimePanelBlueprint"]["timeline"] == "step"


def test_the_figures_follow_the_layout_with_data_heatmaps_twice_and_named_groups_together():
    no_evaluation = lambda v: v.origin != "/evaluation"  # noqa: E731 (a run without truth)
    figures = plan(layout(stored_blueprint(), VIEWS), no_evaluation)
    assert [(f.stem, f.when, [v.name for v in f.views]) for f in figures] == [
        ("p-initial", "first", ["P"]), ("p-final", "last", ["P"]),
        ("pose-sigma", "last", ["Pose sigma"]), ("nis", "last", ["NIS"]),
        ("pose-errors", "last", ["error x", "error y"]),
    ]


def test_a_file_that_is_not_a_recording_is_one_line_before_any_viewer(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a recording")
    for command in ("snapshot", "figures"):
        result = slamviz(command, str(text), "-o", str(tmp_path / "out"), timeout=60)
        assert result.returncode == 2
        assert result.stderr.strip() == f"slamviz: {text}: not a Rerun recording (.rrd): it does not begin as one"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_recording_cut_short_is_one_line_before_any_viewer(recording, tmp_path):
    """A file that ends inside a message (a full disk, a copy stopped) would keep the viewer loading."""
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(recording.read_bytes()[: recording.stat().st_size // 2])
    for command in ("snapshot", "figures"):
        result = slamviz(command, str(cut), "-o", str(tmp_path / "out"), timeout=60)
        assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
        assert result.stderr.startswith(f"slamviz: {cut}: the recording is cut short or damaged (Message payload")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.rrd"]


@pytest.mark.parametrize("make", ["too small", "random bytes", "a directory"])
def test_a_damaged_recording_is_one_line_before_any_viewer(recording, tmp_path, make):
    bad = tmp_path / "bad.rrd"
    data = recording.read_bytes()
    if make == "too small":
        bad.write_bytes(data[:8])
    elif make == "random bytes":
        bad.write_bytes(data[:4] + bytes(range(256)) * 20)
    else:
        bad.mkdir()
    result = slamviz("snapshot", str(bad), "-o", str(tmp_path / "x.png"), timeout=60)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    expected = "expected a recording file, found a directory" if make == "a directory" else "the recording is cut short or damaged ("
    assert result.stderr.startswith(f"slamviz: {bad}: {expected}")
    assert not (tmp_path / "x.png").exists()


def test_the_output_cannot_be_the_recording(recording, tmp_path):
    same = tmp_path / "same.rrd"
    same.write_bytes(recording.read_bytes())
    result = slamviz("snapshot", str(same), "-o", str(tmp_path / ".." / tmp_path.name / "same.rrd"), timeout=60)
    assert result.returncode == 2 and "that is the recording being rendered" in result.stderr
    assert same.read_bytes() == recording.read_bytes()


@pytest.mark.parametrize("command", ["figures", "snapshot"])
def test_an_output_under_a_file_is_refused_before_any_rendering(recording, tmp_path, command):
    """A path below a file cannot be made: said first, not after every figure is rendered."""
    (tmp_path / "afile").write_text("mine")
    result = slamviz(command, str(recording), "-o", str(tmp_path / "afile" / "sub"), timeout=60)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    assert "afile is a file, not a folder; nothing written" in result.stderr
    assert (tmp_path / "afile").read_text() == "mine"


def test_empty_paths_and_timelines_are_refused(recording, tmp_path):
    result = slamviz("figures", str(recording), "-o", "", cwd=tmp_path, timeout=60)
    assert result.returncode == 2 and "expected a path, found ''" in result.stderr and list(tmp_path.iterdir()) == []


def test_the_history_title_names_the_truth_only_when_the_recording_holds_it():
    views = [ViewInfo("h", "History (all past steps)", "2D", "/world")]
    for truth in (False, True):
        (figure,) = plan([(None, views)], lambda view: True, truth)
        assert ("gold crosses the truth" in figure.title) == truth


def test_the_world_views_titles_say_the_update_mode_the_description_states():
    """The update mode appeared in no title: a sequential and a batch figure looked alike."""
    from slamviz.core.filters import FilterConfig
    from slamviz.dataset import load
    from slamviz.sinks.rerun.documents import description, update_mode

    data = load(BUNDLED_DATA)
    for mode in ("sequential", "batch"):
        assert update_mode(description(data, FilterConfig(update=mode), 3.0)) == mode
    assert update_mode("# Evaluation\n\nno mode here") is None
    views = [ViewInfo("h", "History (all past steps)", "2D", "/world"), ViewInfo("n", "NIS", "TimeSeries", "/metrics/nis")]
    history, nis = plan([(None, views[:1]), (None, views[1:])], lambda view: True, False, "batch")
    assert history.title.startswith("The run (batch update): ") and "update" not in nis.title
    (plain,) = plan([(None, views[:1])], lambda view: True)
    assert "update)" not in plain.title


def test_an_associating_runs_history_title_points_to_the_scan_figure():
    """The association's History is a tangle at a map's scale: its title says where the pairings read."""
    history = ViewInfo("h", "History (all past steps)", "2D", "/world")
    scan = ViewInfo("s", "Scan (around the robot)", "2D", "/world/scan")
    with_scan, _ = plan([(None, [history]), (None, [scan])], lambda view: True)
    (without,) = plan([(None, [history])], lambda view: True)
    assert with_scan.title.endswith("drawn in scan.png") and "scan.png" not in without.title


def test_a_big_maps_world_titles_say_that_only_some_landmarks_are_named(recording):
    """Past 60 landmarks the world views name only those the last update observed: their titles say so."""
    from slamviz.sinks.rerun.figures import estimates_at_end

    assert estimates_at_end(recording) == 6  # the course's map at its last step
    views = [ViewInfo("h", "History (all past steps)", "2D", "/world"), ViewInfo("n", "NIS", "TimeSeries", "/metrics/nis")]
    history, nis = plan([(None, views[:1]), (None, views[1:])], lambda view: True, landmarks=151)
    assert history.title.endswith("names only for the landmarks the last update observed, of a map of 151")
    assert "names only" not in nis.title
    (course,) = plan([(None, views[:1])], lambda view: True, landmarks=6)
    assert "names only" not in course.title


def test_views_that_show_the_same_data_get_files_by_their_names():
    heatmap, values = pick_view(VIEWS, "P"), pick_view(VIEWS, "P (values)")
    assert stems_of([heatmap, values]) == ["p", "p-values"]
    assert stems_of([heatmap, pick_view(VIEWS, "NIS")]) == ["p", "nis"]


def test_a_whole_recording_without_a_footer_is_accepted_with_a_note(tmp_path, capsys):
    """A stream that stopped between messages has no footer, yet every message is whole: it reads,
    and a note says that its run may go on past it (a file cut at a message's end is drawn as if
    complete otherwise)."""
    path = tmp_path / "no-footer.rrd"
    code = (
        "import os, rerun as rr\nrec = rr.RecordingStream('t')\nrec.save(r'%s')\n"
        "rec.log('p', rr.Points2D([[0, 0]]))\nrec.flush()\nos._exit(0)" % path
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    check_whole(path)  # no error
    said = capsys.readouterr().err
    assert said.count("\n") == 1 and "has no footer: its run may go on past its last message" in said
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(SlamvizError, match="cut short"):
        check_whole(cut)


# -- with the viewer ---------------------------------------------------------------------------------
def test_without_a_renderer_one_line_and_nothing_written(recording, tmp_path):
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "no-such-driver.json"))
    out = tmp_path / "fig.png"
    result = slamviz("snapshot", str(recording), "-o", str(out), env=env, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().startswith("slamviz: no renderer available:")
    assert "mesa-vulkan-drivers" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


@needs_vulkan
def test_views_in_tabs_that_are_not_showing_render_each_to_its_own_file(recording, tmp_path):
    """Evaluation and NIS sit in tabs behind Narration and Pose sigma in the stored layout."""
    folder = tmp_path / "shots"
    result = slamviz("snapshot", str(recording), "--view", "Evaluation", "--view", "NIS", "--view", "history",
                     "-o", str(folder), timeout=180)
    assert result.returncode == 0, result.stderr
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["evaluation.png", "history-all-past-steps.png", "nis.png"]
    digests = set()
    for name in files:
        width, height, distinct = png_pixels(folder / name)
        assert 200 < width and 200 < height and distinct > 10  # drawn content, not a blank frame
        digests.add(hashlib.sha256((folder / name).read_bytes()).hexdigest())
    assert len(digests) == 3
    assert "step 58" in result.stdout


def pixels_near(path, colour, within=40):
    """How many pixels of the PNG at ``path`` lie within ``within`` of ``colour`` (RGB)."""
    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)
    return int((np.abs(rgb - np.array(colour)).max(axis=2) <= within).sum())


@needs_vulkan
def test_history_paints_the_past_landmark_ellipses_and_current_only_the_present(recording, tmp_path):
    """At the last step History shows step 0's red ellipses under the later green ones; the
    Current view only the present ones, all updated by then: green, no red."""
    folder = tmp_path / "shots"
    result = slamviz("snapshot", str(recording), "--view", "History", "--view", "Current", "-o", str(folder), timeout=180)
    assert result.returncode == 0, result.stderr
    history, current = folder / "history-all-past-steps.png", folder / "current-step.png"
    assert pixels_near(history, style.NEW_LANDMARK) > 500 and pixels_near(history, style.UPDATED_LANDMARK) > 500
    assert pixels_near(current, style.UPDATED_LANDMARK) > 200 and pixels_near(current, style.NEW_LANDMARK) == 0


@needs_vulkan
@pytest.mark.parametrize("to_group", [False, True], ids=["to slamviz", "to its process group"])
def test_sigterm_closes_the_viewer_and_writes_nothing(recording, tmp_path, to_group):
    """SIGTERM as Ctrl-C: one line, exit 143, and no headless viewer left behind. Sent to the
    whole group (a terminal's Ctrl-C, a CI's timeout), it once ended the viewer first and read as
    "no renderer available"."""
    folder = tmp_path / "figures"
    proc = subprocess.Popen([sys.executable, "-m", "slamviz", "figures", str(recording), "-o", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    viewers = []
    for _ in range(200):  # the viewer: a child of the command
        viewers = [pid for pid in os.listdir("/proc") if pid.isdigit() and parent_of(pid) == proc.pid]
        if viewers:
            break
        time.sleep(0.05)
    assert viewers, "the viewer never started"
    time.sleep(1.0)
    if to_group:
        os.killpg(proc.pid, signal.SIGTERM)
    else:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err == "slamviz: stopped by SIGTERM; no output written\n"
    for _ in range(100):
        if not any(os.path.exists(f"/proc/{pid}") and parent_of(pid) is not None for pid in viewers):
            break
        time.sleep(0.1)
    assert not any(os.path.exists(f"/proc/{pid}") and state_of(pid) != "Z" for pid in viewers)
    assert not folder.exists()


def parent_of(pid: str) -> int | None:
    try:
        return int(open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def state_of(pid: str) -> str | None:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


@needs_vulkan
def test_a_time_on_another_timeline_and_its_range(recording, tmp_path):
    early, late = tmp_path / "early.png", tmp_path / "late.png"
    for out, at in ((early, "3"), (late, "29")):
        result = slamviz("snapshot", str(recording), "--view", "History", "--timeline", "t", "--time", at, "-o", str(out), timeout=180)
        assert result.returncode == 0, result.stderr
    assert early.read_bytes() != late.read_bytes()
    result = slamviz("snapshot", str(recording), "--timeline", "t", "--time", "99", "-o", str(tmp_path / "x.png"), timeout=180)
    assert result.returncode == 2 and result.stderr.strip() == "slamviz: t 99 is not in the recording: its t timeline runs from 0 to 29"
    result = slamviz("snapshot", str(recording), "--view", "n", "-o", str(tmp_path / "x.png"), timeout=180)
    assert result.returncode == 2 and "is ambiguous: it names 'Narration', 'NIS per dof, 95% band grey'" in result.stderr
    assert not (tmp_path / "x.png").exists()


@needs_vulkan
def test_figures_of_the_bundled_run_are_titled_distinct_pngs(recording, tmp_path):
    folder = tmp_path / "figures"
    result = slamviz("figures", str(recording), "-o", str(folder), timeout=300)
    assert result.returncode == 0, result.stderr
    files = sorted(p.name for p in folder.iterdir())
    assert files == sorted([
        "history-all-past-steps.png", "current-step.png", "legend.png", "pose-sigma.png", "pose-sigma-theta.png",
        "nis.png", "landmark-variance.png", "p-initial.png", "p-final.png", "correlation-initial.png",
        "correlation-final.png", "evaluation.png",
    ])
    digests = {hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in files}
    assert len(digests) == len(files)
    for name in files:
        width, height, distinct = png_pixels(folder / name)
        assert width > 300 and height > 150 and distinct > 10
        left, right = blank_sides(folder / name)
        assert max(left, right) < 0.05 * width, f"{name}: blank margins of {left} and {right} of {width} pixels"
    for view in ("history-all-past-steps.png", "current-step.png"):  # the truth's six crosses, each seen
        assert gold_marks(folder / view) == 6, view


def pixels(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def blank_sides(path) -> tuple[int, int]:
    """The columns of background at the left and at the right of a figure, below its title."""
    image = pixels(path)[80:]
    content = np.flatnonzero((np.abs(image - image[0, 0]).sum(axis=2) > 12).sum(axis=0) >= 3)
    return int(content[0]), int(image.shape[1] - 1 - content[-1])


def gold_marks(path) -> int:
    """How many separate marks of the truth's gold the picture shows: blobs of 40 pixels or more,
    once the pieces a line drawn across a mark leaves are joined (a 4-pixel dilation)."""
    from scipy import ndimage

    gold = (np.abs(pixels(path) - np.array(style.TRUTH[:3])).sum(axis=2) < 60)
    labels, count = ndimage.label(ndimage.binary_dilation(gold, iterations=4))
    sizes = ndimage.sum(gold, labels, index=np.arange(1, count + 1))  # the gold pixels in each joined mark
    return int((sizes >= 40).sum())


@pytest.fixture(scope="module")
def substeps(tmp_path_factory):
    out = tmp_path_factory.mktemp("substeps") / "substeps.rrd"
    assert slamviz("play", str(BUNDLED_DATA), "--substeps", "--save", str(out)).returncode == 0
    return out


def test_the_first_updates_corrections_are_found_on_the_substep_timeline(substeps):
    """The course's first update corrects its 6 landmarks one at a time: substeps 3 to 8 (1 is
    the initialisation, 2 the first predict; the last correction shares its step's tick)."""
    from slamviz.core.filters import EkfSlam
    from slamviz.core.run import run_steps
    from slamviz.dataset import load
    from slamviz.sinks.rerun.figures import updates_corrections

    steps = list(run_steps(EkfSlam(), load(BUNDLED_DATA)))
    first_update = next(step for step in steps if step.kind == "update" and step.innovations)
    assert len(first_update.innovations) == 6 and [s.kind for s in steps[:3]] == ["init", "predict", "update"]
    assert updates_corrections(substeps)[0] == (3, 4, 5, 6, 7, 8)


def test_each_updates_corrections_are_a_run_of_their_own():
    """Updates part at a predict's tick, and at an update's own tick (its last correction's), so
    that two updates with no control between them are not joined (a panel once showed the
    predict after them, another the second update's rays without the first's)."""
    from slamviz.sinks.rerun.figures import runs

    assert runs([3, 5, 6, 9], {4, 6, 9}) == [(3,), (5, 6), (9,)]  # a predict at 4
    assert runs([2, 3, 4, 5], {1, 2, 5}) == [(2,), (3, 4, 5)]  # two observe lines in a row
    assert runs([], set()) == []


def test_a_substeps_recording_whose_first_update_has_one_correction_says_which_update_it_shows(tmp_path):
    """Two observe lines in a row: one correction, then three. The figure shows the second update's
    three, titled as the first update with two corrections or more."""
    from slamviz.sinks.rerun.figures import substeps_title, updates_corrections

    data = tmp_path / "two-updates.log"
    data.write_text("slamviz-log 1\n"
                    "observe 0 1.107149 6.708204 1 0.851966 10.630146 2 1.176005 13.000000 3 0.380506 10.770330\n"
                    "observe 0 1.107149 6.708204\n"
                    "observe 1 0.851966 10.630146 2 1.176005 13.000000 3 0.380506 10.770330\n"
                    "control 1.0 0.0\n")
    out = tmp_path / "two.rrd"
    done = slamviz("play", str(data), "--substeps", "--save", str(out))
    assert done.returncode == 0, done.stderr
    runs = updates_corrections(out)
    assert runs[:2] == [(2,), (3, 4, 5)]
    run = next(r for r in runs if len(r) >= 2)
    assert substeps_title(run, run is runs[0]).startswith("The first update with two corrections or more, one sequential")
    assert substeps_title((3, 4, 5, 6, 7, 8, 9, 10), True).startswith(
        "The first update, one sequential correction at a time (the first 6 of its 8):")


@needs_vulkan
@pytest.mark.slow
def test_figures_of_a_substeps_recording_draw_each_correction_of_the_first_update(substeps, tmp_path):
    """`figures` drew a --substeps recording at its last step only, as any other. Now one more
    figure shows the first update's corrections one per panel: each turns one more landmark's
    ellipse green, so the green grows from panel to panel."""
    from PIL import Image

    folder = tmp_path / "figures"
    result = slamviz("figures", str(substeps), "-o", str(folder), timeout=300)
    assert result.returncode == 0, result.stderr
    assert "current-step-substeps.png (The first update, one sequential correction at a time, substeps 3-8)" in result.stdout
    image = np.asarray(Image.open(folder / "current-step-substeps.png").convert("RGB"), dtype=np.int16)
    height, width, _ = image.shape
    top = int(0.06 * height)  # the title's line
    middle = (height + top) // 2
    green = (image[..., 1] > image[..., 0] + 60) & (image[..., 1] > image[..., 2] + 40)
    panels = [green[y0:y1, c * width // 3 : (c + 1) * width // 3].sum() for y0, y1 in ((top, middle), (middle, height))
              for c in range(3)]
    assert all(a < b for a, b in itertools.pairwise(panels)) and panels[0] > 0, panels
