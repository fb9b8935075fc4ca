"""The parser accepts what real course files contain and types every record."""

from __future__ import annotations

import numpy as np
from conftest import assert_same_records

from slamviz.core.records import Control, Measurement
from slamviz.dataset import format_course, parse_course, parse_truth


def test_accepts_tabs_spaces_trailing_separators_crlf_blank_lines_and_no_final_newline(tmp_path):
    text = "1.1\t6.7 \t1.3  12.4\t\r\n\r\n  3.0 0.0\t\r\n\n1.2\t6.1\t1.4\t12.0"
    path = tmp_path / "quirky.txt"
    path.write_bytes(text.encode())
    data = parse_course(path)
    assert data.k == 2
    assert data.first.line == 1 and data.first.landmark_ids == (0, 1)
    np.testing.assert_array_equal(data.first.z, [[1.1, 6.7], [1.3, 12.4]])
    control, measurement = data.records
    assert control == Control(3.0, 0.0, 3)
    assert isinstance(measurement, Measurement) and measurement.line == 5
    np.testing.assert_array_equal(measurement.z, [[1.2, 6.1], [1.4, 12.0]])


def test_records_are_read_only(tmp_path):
    path = tmp_path / "d.txt"
    path.write_text("1 2 3 4\n")
    data = parse_course(path)
    assert not data.first.z.flags.writeable


def test_course_format_round_trips_through_the_parser(tmp_path):
    path = tmp_path / "d.txt"
    path.write_text("0.1 2.5 -3.0 4.25\n3 0\n0.2 2.4 -2.9 4.2\n1 1.0471975511965976\n")
    data = parse_course(path)
    again = tmp_path / "again.txt"
    again.write_text(format_course(data.first, data.records))
    data2 = parse_course(again)
    assert_same_records((data.first, *data.records), (data2.first, *data2.records))


def test_truth_file_and_inline_list_agree(tmp_path):
    path = tmp_path / "truth.txt"
    path.write_text("3 6\r\n3\t12\n\n7 8\n")
    from_file, inline = parse_truth(str(path), 3), parse_truth("3,6;3,12;7,8", 3)
    for truth in (from_file, inline):
        assert sorted(truth.landmarks) == [0, 1, 2] and truth.poses is None
        np.testing.assert_array_equal(truth.positions([0, 1, 2]), [[3, 6], [3, 12], [7, 8]])
