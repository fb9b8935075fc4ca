"""Every rejection of bad input, through the real command: one line naming FILE:LINE, exit 2."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys

import pytest
from conftest import ROOT, slamviz

GOOD_FIRST = "1.1\t6.7\t1.3\t12.4\n"


CASES = [
    ("empty", b"", "empty.txt:1: expected a first line measuring every landmark", None),
    ("blank lines only", b"\n  \n\t\n", "blank.txt:1: expected a first line", None),
    ("first line odd", b"1 2 3\n3 0\n", "odd.txt:1: expected a first line measuring every landmark "
     "(an even count of beta r numbers), found 3 numbers", None),
    ("k = 1", b"0.5 4.0\n3 0\n0.4 3.0\n", "k1.txt:1: expected a first line of 2k numbers with "
     "k >= 2, found 2: with k = 1 a 2-number line could be a control or a measurement", None),
    ("wrong count", (GOOD_FIRST + "3 0\n1 2 3\n").encode(), "count.txt:3: expected 2 numbers "
     "(a control d alpha) or 4 (a measurement of 2 landmarks), found 3", None),
    ("not a number", (GOOD_FIRST + "3 zero\n").encode(), "word.txt:2: expected numbers, found "
     "'zero' (field 2)", None),
    ("nan", (GOOD_FIRST + "3 nan\n").encode(), "nan.txt:2: expected finite numbers, found 'nan' "
     "(field 2)", None),
    ("infinite", (GOOD_FIRST + "inf 0\n").encode(), "inf.txt:2: expected finite numbers, found "
     "'inf' (field 1)", None),
    ("overflow", (GOOD_FIRST + "3 0\n1 1e400 1 2\n").encode(), "overflow.txt:3: expected finite "
     "numbers, found '1e400' (field 2)", None),
    ("negative range", (GOOD_FIRST + "3 0\n1 2 0.5 -1\n").encode(), "negative.txt:3: expected a "
     "positive range for landmark 1 (field 4), found -1.0", None),
    ("zero range", b"1 0 1 2\n", "zero.txt:1: expected a positive range for landmark 0 (field 2), "
     "found 0.0", None),
    ("binary", (GOOD_FIRST + "3 0\n").encode() + b"\x89PNG\x00\xff\n", "binary.txt:3: expected "
     "text, found binary bytes", None),
    ("binary after CRs", (GOOD_FIRST + "3 0\n").replace("\n", "\r").encode() + b"\x89PNG\x00\xff\r",
     "binary-after-crs.txt:3: expected text, found binary bytes", None),
    ("truth count", GOOD_FIRST.encode(), "--truth: expected 2 landmarks (as many as the data file "
     "measures), found 3", "1,2;3,4;5,6"),
    ("truth token", GOOD_FIRST.encode(), "--truth:2: expected numbers, found 'y' (field 2)",
     "1,2;3,y"),
    ("truth missing", GOOD_FIRST.encode(), "nowhere.txt: expected a readable file, found no such "
     "file", "nowhere.txt"),
]


@pytest.mark.parametrize("case, content, message, truth", CASES, ids=[c[0] for c in CASES])
def test_bad_input_gives_one_line_and_exit_2(tmp_path, case, content, message, truth):
    name = message.split(":")[0] if not message.startswith(("--truth", "nowhere")) else "data.txt"
    (tmp_path / name).write_bytes(content)
    args = ["eval", name] + (["--truth", truth] if truth else [])
    result = slamviz(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("slamviz: " + message), lines[0]
    assert "Traceback" not in result.stderr


def test_truth_file_with_wrong_count_names_the_file(tmp_path):
    (tmp_path / "data.txt").write_text(GOOD_FIRST)
    (tmp_path / "truth.txt").write_text("3 6\n3 12\n7 8\n")
    result = slamviz("eval", "data.txt", "--truth", "truth.txt", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "slamviz: truth.txt: expected 2 landmarks (as many as the data file measures), found 3"
    )


def test_truth_file_with_bad_line_names_file_and_line(tmp_path):
    (tmp_path / "data.txt").write_text(GOOD_FIRST)
    (tmp_path / "truth.txt").write_text("3 6\n\n3 12 5\n")
    result = slamviz("eval", "data.txt", "--truth", "truth.txt", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == "slamviz: truth.txt:3: expected two numbers 'x y', found 3 numbers"


def test_missing_data_file(tmp_path):
    result = slamviz("eval", "absent.txt", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == "slamviz: absent.txt: expected a readable file, found no such file"


def test_directory_as_data_file(tmp_path):
    (tmp_path / "folder").mkdir()
    result = slamviz("eval", "folder", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == "slamviz: folder: expected a text file, found a directory"


def test_unreadable_truth_directory(tmp_path):
    (tmp_path / "data.txt").write_text(GOOD_FIRST)
    (tmp_path / "truthdir").mkdir()
    result = slamviz("eval", "data.txt", "--truth", "truthdir", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == "slamviz: truthdir: expected a text file, found a directory"


def test_bad_option_value_is_a_usage_error(tmp_path):
    (tmp_path / "data.txt").write_text(GOOD_FIRST)
    result = slamviz("eval", "data.txt", "--sigma-x", "-1", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr == "slamviz eval: argument --sigma-x: expected a positive number, found '-1' (see slamviz eval --help)\n"


@pytest.mark.parametrize("args, says", [
    (["snapshot"], "slamviz snapshot: the following arguments are required: REC.rrd, -o/--output"),
    (["nosuch"], "slamviz: argument COMMAND: invalid choice: 'nosuch'"),
    (["snapshot", "x.rrd", "-o", "x.png", "--step", "soon"], "slamviz snapshot: argument --step: expected a whole number"),
    (["simulate", "course", "-o", ""], "slamviz simulate: argument -o/--output: expected a path, found ''"),
    (["check", "s.py", "-o", ""], "slamviz check: argument -o/--output: expected a path, found ''"),
    (["export-tum", "course", "-o", ""], "slamviz export-tum: argument -o/--output: expected a path, found ''"),
])
def test_usage_errors_are_one_line_naming_the_help(tmp_path, args, says):
    result = slamviz(*args, cwd=tmp_path)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.startswith(says) and result.stderr.count("\n") == 1 and "--help)" in result.stderr


def test_an_empty_save_path_is_refused_not_taken_for_the_default(tmp_path):
    """``--save "$OUT"`` with OUT unset: an error, not a recording at recordings/<stem>.rrd."""
    result = slamviz("play", "course", "--save", "", cwd=tmp_path)
    assert (result.returncode, result.stderr) == (2, "slamviz: --save: expected a path, found ''\n")
    assert list(tmp_path.iterdir()) == []


def test_an_output_that_cannot_be_written_is_one_line(tmp_path):
    (tmp_path / "adir").mkdir()
    result = slamviz("simulate", "course", "-o", "adir", cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.strip() == "slamviz: adir: expected a file to write, found a directory"
    result = slamviz("simulate", "course", "-o", "/proc/no/such.txt", cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.startswith("slamviz: /proc/no/such.txt: cannot write there")


def test_simulate_writes_both_files_or_neither(tmp_path):
    (tmp_path / "adir").mkdir()
    result = slamviz("simulate", "course", "-o", "data.txt", "--truth-out", "adir", cwd=tmp_path)
    assert result.returncode == 2 and not (tmp_path / "data.txt").exists()


def test_json_and_stdout_are_refused_together(tmp_path):
    from conftest import BUNDLED_DATA

    result = slamviz("sweep", str(BUNDLED_DATA), "--study", "sigmas", "--json", "--stdout", cwd=tmp_path)
    assert result.returncode == 2 and "--json and --stdout would share stdout" in result.stderr


@pytest.mark.parametrize("command", [
    ["eval", "data/data.txt", "--json"],
    ["fetch-path", "course"],
    ["simulate", "course", "-o", "{out}"],
    ["play", "data/data.txt", "--save", "{out}"],
])
def test_a_closed_stdout_is_one_line_and_exit_2_with_nothing_written(tmp_path, command):
    out = tmp_path / "out.file"
    argv = " ".join(shlex.quote(a.format(out=out)) for a in command)
    done = subprocess.run(["bash", "-c", f"{shlex.quote(sys.executable)} -m slamviz {argv} >&-"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2 and done.stderr == "slamviz: cannot write the output: standard output is closed\n"
    assert not out.exists()


@pytest.mark.parametrize("given, says", [
    ("/dev/zero", "/dev/zero: expected a regular file, found a character device"),
    ("/dev/urandom", "/dev/urandom: expected a regular file, found a character device"),
    ("FIFO", "expected a regular file, found a pipe"),
    ("", "'': expected a file name, found an empty one"),
])
def test_an_input_that_would_block_or_never_end_is_refused_at_once(tmp_path, given, says):
    if given == "FIFO":
        given = str(tmp_path / "fifo")
        os.mkfifo(given)  # no writer: reading it would wait for ever
    done = slamviz("eval", given, timeout=30)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and says in done.stderr


@pytest.mark.parametrize("argv, says", [
    (["simulate", "course", "-o", "{out}", "--steps", "100000000000000000000"],
     "argument --steps: expected a whole number from 1 to 1,000,000"),
    (["simulate", "loop", "-o", "{out}", "--landmarks", "10000000"],
     "argument --landmarks: expected a whole number from 1 to 100,000"),
    (["simulate", "city", "-o", "{out}", "--step-length", "1e26"],
     "argument --step-length: expected a positive number at most 40"),
    (["consistency", "loop", "--runs", "100000000000000000000"],
     "argument --runs: expected a whole number from 1 to 10,000"),
    (["consistency", "loop", "--runs", "1e26"], "argument --runs: expected a whole number"),
    (["check", "examples/student_ekf.py", "--workers", "100000000000000000000"],
     "argument --workers: expected a whole number from 1 to 1,024"),
    (["simulate", "course", "-o", "{out}", "--truth-out", "{out}"], "-o and --truth-out name one file"),
    (["eval", "data/data.txt", "--tum-every-step"], "--tum-every-step says which poses --tum-out writes"),
    (["play", "data/data.txt", "--tum-every-step", "--save", "{out}"], "give --tum-out DIR too"),
    (["play", "data/data.txt", "--jacobians", "current,ideal", "--save", "{out}"],
     "this command runs one, found 2 (current,ideal): 'slamviz consistency' runs several side by side"),
    (["consistency", "course", "--jacobians", "first-estimate,first-estimate"], "each name once"),
    (["eval", "data/data.txt", "--jacobians", "fej"], "expected one of current, first-estimate"),
    (["play", "data/data.txt", "--filter", "examples/student_ekf.py", "--jacobians", "first-estimate", "--save", "{out}"],
     "drop --update, --init-cross-cov, --jacobians"),
    (["eval", "data/data.txt", "--jacobians", "ideal"], "this data has no true trajectory"),
])
def test_values_beyond_their_bounds_are_one_line_naming_the_bound(tmp_path, argv, says):
    out = tmp_path / "out.txt"
    done = slamviz(*(a.format(out=out) for a in argv), cwd=ROOT, timeout=60)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and says in done.stderr, done.stderr
    assert not out.exists()


NOT_ASCII_DECIMALS = ["1_000", "\u0661\u0660", "\uff11\uff10", " 10", "10 ", "10\u00a0"]
NUMBER_OPTIONS = [["simulate", "course", "-o", "{out}", "--steps"], ["eval", "data/data.txt", "--gate"],
                  ["sweep", "data/data.txt", "--param"]]


@pytest.mark.parametrize("option, value", [
    (option, value) for option in NUMBER_OPTIONS for value in NOT_ASCII_DECIMALS
    if option[-1] != "--param" or value == value.strip()  # --param's lists take spaces around their commas
])
def test_option_numbers_are_ascii_decimals_as_in_the_data(tmp_path, option, value):
    """Python's int and float read these; the data formats do not, and neither do the options."""
    out = tmp_path / "out.txt"
    argv = [a.format(out=out) for a in option] + [f"sigma_x={value},0.2" if option[-1] == "--param" else value]
    done = slamviz(*argv, cwd=ROOT, timeout=60)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "expected" in done.stderr or "takes numbers" in done.stderr, done.stderr
    assert not out.exists()


@pytest.mark.parametrize("argv", [
    ["eval", "data/data.txt", "--json"],
    ["check", "examples/student_ekf.py", "--format", "gradescope"],
])
def test_output_cut_short_by_a_file_size_limit_is_an_error_not_success(tmp_path, argv):
    import resource

    out = tmp_path / "out.json"
    # No bytecode written under the limit: Python's own .pyc writer would leave truncated caches behind.
    quiet = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    with out.open("w") as stdout:
        done = subprocess.run([sys.executable, "-m", "slamviz", *argv], stdout=stdout, stderr=subprocess.PIPE,
                              text=True, cwd=ROOT, timeout=120, env=quiet,
                              preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (3000, 3000)))
    assert done.returncode == 2 and done.stderr == "slamviz: cannot write the output: File too large\n"
