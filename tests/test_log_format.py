"""The slamviz log format: what it accepts, and each rejection as one FILE:LINE line, exit 2."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import slamviz

from slamviz.core.records import Control
from slamviz.dataset import load

GOOD = """# written by hand
slamviz-log 1
setting scenario handmade
landmark 0 3 6
landmark 4 7.5 8   # ids need not be contiguous
pose 0 0 0
observe 0 1.107 6.708
control 3 0
pose 3 0 0
observe 0 1.571 6.0 4 1.2 8.5
"""


def test_a_hand_written_log_parses(tmp_path):
    path = tmp_path / "hand.log"
    path.write_bytes(GOOD.replace("\n", "\r\n").encode())
    data = load(path)
    assert data.format == "log" and data.k == 2 and data.settings == {"scenario": "handmade"}
    assert data.first.landmark_ids == (0,) and data.first.line == 7
    control, second = data.records
    assert control == Control(3.0, 0.0, 8)
    assert second.landmark_ids == (0, 4) and second.line == 10
    np.testing.assert_array_equal(second.z, [[1.571, 6.0], [1.2, 8.5]])
    np.testing.assert_array_equal(data.truth.poses, [[0, 0, 0], [3, 0, 0], [3, 0, 0]])
    np.testing.assert_array_equal(data.truth.positions([4, 0]), [[7.5, 8], [3, 6]])


def test_eval_and_json_work_on_a_log(tmp_path):
    path = tmp_path / "hand.log"
    path.write_text(GOOD)
    result = slamviz("eval", str(path))
    assert result.returncode == 0, result.stderr
    assert [line.split()[0] for line in result.stdout.splitlines() if line.startswith("L")] == ["L0", "L4"]


def test_poses_are_optional(tmp_path):
    path = tmp_path / "nopose.log"
    path.write_text("slamviz-log 1\nobserve 2 0.5 3.0\ncontrol 1 0\nobserve 2 0.6 2.1\n")
    data = load(path)
    assert data.truth is None and data.k == 1 and len(data.records) == 2


CASES = [
    ("slamviz-log 2\nobserve 0 1 2\n", 1, "expected the header 'slamviz-log 1', found 'slamviz-log 2'"),
    ("slamviz-log 1\n", 1, "expected at least one observe or scan line, found none"),
    ("slamviz-log 1\nlook 0 1 2\n", 2, "expected one of setting, landmark, pose, observe, scan, sources, control, found 'look'"),
    ("slamviz-log 1\nscan 0.1\n", 2, "expected 'scan' then pairs BETA R, found 1 values"),
    ("slamviz-log 1\nscan 0.1 2 0.2 -1\n", 2, "expected a positive range for return 1 (field 5), found -1.0"),
    ("slamviz-log 1\nobserve 0 1 2\nsources 0\n", 3, "expected a sources line only right after a scan line, once"),
    ("slamviz-log 1\nscan 0.1 2 0.2 3\nsources 0\n", 3, "expected one source per return of the scan (2), found 1"),
    ("slamviz-log 1\nscan 0.1 2\nsources x\n", 3, "expected a landmark id (a whole number >= 0), found 'x' (field 2)"),
    ("slamviz-log 1\nscan 0.1 2\nsources 0\nsources 0\n", 4, "expected a sources line only right after a scan line, once"),
    ("slamviz-log 1\ncontrol 1 0\n", 2, "expected an observe or scan line first (what the robot sees where it starts), found a control"),
    ("slamviz-log 1\nobserve 0 1\n", 2, "expected 'observe' then triples ID BETA R, found 2 values"),
    ("slamviz-log 1\nobserve x 1 2\n", 2, "expected a landmark id (a whole number >= 0), found 'x' (field 2)"),
    ("slamviz-log 1\nobserve -1 1 2\n", 2, "expected a landmark id (a whole number >= 0), found '-1' (field 2)"),
    ("slamviz-log 1\nobserve 0 1 2 0 1 3\n", 2, "expected each landmark once per observe line, found landmark 0 twice"),
    ("slamviz-log 1\nobserve 0 1 nan\n", 2, "expected finite numbers, found 'nan' (field 4)"),
    ("slamviz-log 1\nobserve 3 1 0\n", 2, "expected a positive range for landmark 3 (field 4), found 0.0"),
    ("slamviz-log 1\nobserve 0 1 2\ncontrol 1 zero\n", 3, "expected numbers, found 'zero' (field 3)"),
    ("slamviz-log 1\nobserve 0 1 2\ncontrol 1\n", 3, "expected 'control D ALPHA', found 1 values"),
    ("slamviz-log 1\npose 0 0 0\nobserve 0 1 2\ncontrol 1 0\nobserve 0 1 2\n", 5,
     "expected a pose line after the control on line 4"),
    ("slamviz-log 1\npose 0 0 0\nobserve 0 1 2\ncontrol 1 0\n", 4,
     "expected a pose line after this control, found the end of the file"),
    ("slamviz-log 1\nobserve 0 1 2\npose 0 0 0\n", 3,
     "expected true poses from the start (before the first record), found the first one here"),
    ("slamviz-log 1\nlandmark 0 1\nobserve 0 1 2\n", 2, "expected 'landmark ID X Y', found 2 values"),
    ("slamviz-log 1\nlandmark 0 1 1\nlandmark 0 2 2\nobserve 0 1 2\n", 3,
     "expected each landmark's truth once, found landmark 0 again"),
    ("slamviz-log 1\nlandmark 0 1 1\nobserve 0 1 2 1 1 2\n", 3,
     "expected truth for every observed landmark (or none), missing [1]"),
    ("slamviz-log 1\nlandmark 0 1 1\nscan 1 2\nsources 0\ncontrol 1 0\nscan 1 2 1 3\nsources 0 7\n", 6,
     "expected truth for every observed landmark (or none), missing [7]"),
    ("slamviz-log 1\nsetting seed\nobserve 0 1 2\n", 2, "expected 'setting NAME VALUE', found 1 words after it"),
    ("slamviz-log 1\npose 0 0 inf\nobserve 0 1 2\n", 2, "expected finite numbers, found 'inf' (field 4)"),
]


@pytest.mark.parametrize("text, line, message", CASES, ids=[c[2][:40] for c in CASES])
def test_rejections_name_file_and_line(tmp_path, text, line, message):
    (tmp_path / "bad.log").write_text(text)
    result = slamviz("eval", "bad.log", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == f"slamviz: bad.log:{line}: {message}"


def test_truth_option_is_refused_for_a_log(tmp_path):
    (tmp_path / "a.log").write_text(GOOD)
    result = slamviz("eval", "a.log", "--truth", "1,2;3,4", cwd=tmp_path)
    assert result.returncode == 2
    assert "a slamviz log carries its own truth" in result.stderr


def test_a_pose_line_between_records_that_follows_no_control_is_refused(tmp_path):
    (tmp_path / "p.log").write_text("slamviz-log 1\npose 0 0 0\nobserve 0 1 2\npose 5 5 1\n")
    result = slamviz("eval", "p.log", cwd=tmp_path)
    assert result.returncode == 2
    assert "p.log:4: expected a pose line only at the start and after each control" in result.stderr


def test_a_non_ascii_digit_is_not_an_id(tmp_path):
    (tmp_path / "u.log").write_text("slamviz-log 1\nobserve \u00b2 1 2\n", encoding="utf-8")
    result = slamviz("eval", "u.log", cwd=tmp_path)
    assert result.returncode == 2 and "u.log:2: expected a landmark id" in result.stderr


def test_play_works_when_the_robot_starts_seeing_nothing(tmp_path):
    (tmp_path / "blind.log").write_text(
        "slamviz-log 1\npose 0 0 0\nobserve\ncontrol 1 0\npose 1 0 0\nobserve 3 0.5 4.0\n"
        "control 1 0\npose 2 0 0\nobserve 3 0.7 3.2\n"
    )
    out = tmp_path / "blind.rrd"
    result = slamviz("play", "blind.log", "--save", str(out), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr and out.stat().st_size > 0
