"""The parsers accept what real files contain and type every record; numbers are ASCII decimals
in every format, ids are bounded and every echoed token is cut to a readable length."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_same_records
from inprocess import one_line_error, run_cli

from slamviz.core.records import Control, Measurement
from slamviz.dataset import format_course, load, parse_course, parse_truth
from slamviz.dataset.text import ID_DIGITS, SHOWN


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


def test_lines_ended_by_a_carriage_return_alone_are_lines(tmp_path):
    """A classic Mac's endings (Excel's "Macintosh" CSV): each CR ends a line, as LF and CR LF do;
    before, the whole file was one line of 1 + 2 + 1 measurements' numbers."""
    path = tmp_path / "mac.txt"
    path.write_bytes(b"1.1 6.7 1.3 12.4\r3.0 0.0\r\r1.2 6.1 1.4 12.0\r")
    data = parse_course(path)
    control, measurement = data.records
    assert control == Control(3.0, 0.0, 2) and measurement.line == 4
    np.testing.assert_array_equal(measurement.z, [[1.2, 6.1], [1.4, 12.0]])


@pytest.mark.parametrize("scenario", ["course", "loop"])
def test_a_byte_order_mark_windows_editors_write_is_read_past(tmp_path, scenario):
    """A log saved by Notepad starts with U+FEFF: it was read as course-format numbers and refused."""
    from slamviz.dataset.log import format_log
    from slamviz.dataset.simulate import Scenario

    sim = Scenario(scenario, steps=4).run()
    plain, marked = tmp_path / "plain.log", tmp_path / "marked.log"
    plain.write_text(format_log(sim.first, sim.records, sim.truth, {}))
    marked.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert load(marked).format == "log"
    assert_same_records(load(plain).records, load(marked).records)
    course = tmp_path / "course.txt"
    course.write_bytes(b"\xef\xbb\xbf1.1 6.7 1.3 12.4\n3.0 0.0\n")
    assert load(course).first.z[0, 0] == 1.1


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


# -- numbers: ASCII decimals only; ids bounded; echoed tokens cut ---------------------------------

GOOD_FIRST = "1.1\t6.7\t1.3\t12.4\n"
ISAM = "ODOMETRY 0 1 1.0 0.0 0.1 0.01 0 0 0.02 0 0.005\nLANDMARK 1 7 5.0 1.0 0.4 0.1 0.3\n"
LOG = "slamviz-log 1\nobserve 0 1.1 6.7 3 1.3 12.4\ncontrol 3 0\n"

#: Tokens Python's float() reads as numbers but the formats do not: Arabic-Indic three,
#: fullwidth 3.5, an underscore separator.
NOT_ASCII_DECIMALS = ["\u0663", "\uff13.\uff15", "1_000"]


@pytest.mark.parametrize("token", NOT_ASCII_DECIMALS)
@pytest.mark.parametrize("fmt", ["course", "log", "isam", "truth"])
def test_numbers_python_reads_but_the_formats_do_not_are_refused(tmp_path, capsys, fmt, token):
    data = tmp_path / "d.txt"
    args = ["eval", data]
    if fmt == "course":
        data.write_text(GOOD_FIRST + f"3 {token}\n", encoding="utf-8")
        where, field = "d.txt:2", 2
    elif fmt == "log":
        data.write_text(LOG.replace("control 3 0", f"control 3 {token}"), encoding="utf-8")
        where, field = "d.txt:3", 3
    elif fmt == "isam":
        data.write_text(ISAM.replace("5.0 1.0", f"{token} 1.0"), encoding="utf-8")
        where, field = "d.txt:2", 4
    else:
        data.write_text(GOOD_FIRST)
        (tmp_path / "t.txt").write_text(f"3 6\n{token} 12\n", encoding="utf-8")
        args += ["--truth", tmp_path / "t.txt"]
        where, field = "t.txt:2", 1
    assert float(token) > 0  # what makes this worth a test: Python itself reads it
    line = one_line_error(*run_cli(capsys, *args))
    # Escaped, so that a fullwidth '3' does not look like a '3' in the message.
    assert f"{where}: expected numbers in ASCII decimal notation, found {token!a} (field {field})" in line


def test_only_ascii_whitespace_separates_tokens(tmp_path, capsys):
    (tmp_path / "d.txt").write_text(GOOD_FIRST + "3\u00a00\n", encoding="utf-8")  # a no-break space
    line = one_line_error(*run_cli(capsys, "eval", tmp_path / "d.txt"))
    assert "d.txt:2: expected numbers, found '3\\xa00' (field 1)" in line


@pytest.mark.parametrize("text", ["-2.5e-3", "+.5", "5.", "1E+2", "0.0", "-0", "007"])
def test_every_decimal_form_repr_or_a_person_writes_is_read(tmp_path, text):
    path = tmp_path / "d.txt"
    path.write_text(GOOD_FIRST + f"{text} 0\n")
    assert parse_course(path).records[0].d == float(text)


@pytest.mark.parametrize("fmt", ["log", "isam"])
def test_ids_are_bounded_in_length_with_a_clear_message(tmp_path, capsys, fmt):
    path = tmp_path / "d.txt"
    long_id, longest = "9" * 4301, "9" * ID_DIGITS  # 4301 digits: Python's int() itself refuses
    if fmt == "log":
        path.write_text(f"slamviz-log 1\nobserve {long_id} 1.1 6.7\n")
        where, field = "d.txt:2", 2
    else:
        path.write_text(ISAM.replace("LANDMARK 1 7", f"LANDMARK 1 {long_id}"))
        where, field = "d.txt:2", 3
    line = one_line_error(*run_cli(capsys, "eval", path))
    assert f"{where}: expected " in line
    assert f"of at most {ID_DIGITS} digits, found '{'9' * SHOWN}'... (4301 characters) (field {field})" in line
    path.write_text(path.read_text().replace(long_id, longest))  # the longest id allowed is read
    data = load(path)
    assert int(longest) in {j for r in (data.first, *data.records) for j in getattr(r, "landmark_ids", ())}


HUGE = "x" * 1_000_000


@pytest.mark.parametrize(
    "content, shown",
    [
        (GOOD_FIRST + f"3 {HUGE}\n", HUGE),  # a number
        (f"slamviz-log 1\n{HUGE} 1 2\n", HUGE),  # a log keyword
        (f"slamviz-log {HUGE}\n", f"slamviz-log {HUGE}"),  # a log header
        (f"slamviz-log 1\nobserve {HUGE} 1 2\n", HUGE),  # a landmark id
        (ISAM + f"{HUGE} 1 2 3\n", HUGE),  # an iSAM tag
    ],
    ids=["number", "log keyword", "log header", "id", "isam tag"],
)
def test_a_huge_token_is_echoed_cut_with_its_length(tmp_path, capsys, content, shown):
    (tmp_path / "d.txt").write_text(content)
    line = one_line_error(*run_cli(capsys, "eval", tmp_path / "d.txt"))
    assert len(line) < 250, line[:300]
    assert f"found {shown[:SHOWN]!r}... ({len(shown)} characters)" in line


@pytest.mark.parametrize("name, text, line", [
    ("course.txt", "0.0 5.0 0.2 4.0\n1.0 0.0\n1e308 5.0 0.2 4.0\n", 3),
    ("course.txt", "0.0 5.0 -2e6 4.0\n", 1),
    ("b.log", "slamviz-log 1\nsetting sensor bearing\nobserve 0 0.2\ncontrol 1.0 0.1\nobserve 0 -3e7\n", 5),
])
def test_a_bearing_beyond_any_angle_is_refused_at_its_line(tmp_path, capsys, name, text, line):
    """Wrapping 1e308 rad returns noise (the map had a landmark at (-9.3, -6.8) from it)."""
    (tmp_path / name).write_text(text)
    one_line_error(*run_cli(capsys, "eval", tmp_path / name), f"{name}:{line}: a bearing of", "rad")


def test_a_bearing_of_a_few_turns_is_read_as_its_angle(tmp_path):
    (tmp_path / "turns.txt").write_text(f"{0.3 + 4 * np.pi!r} 5.0 0.2 4.0\n1.0 0.0\n0.3 5.0 0.2 4.0\n")
    data = load(tmp_path / "turns.txt")
    assert data.first.z[0, 0] == pytest.approx(0.3 + 4 * np.pi)
