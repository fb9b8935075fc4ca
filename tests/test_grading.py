"""A whole class at once: many submissions in parallel, each with its time limit, a table, JSON,
and Gradescope's results.json."""

from __future__ import annotations

import contextlib
import json
import signal
import time
from pathlib import Path

import pytest
from conftest import foreground, signal_group, slamviz
from students import BUGS, CORRECT, HABITS, student_file

from slamviz.teaching.check import SUITES
from slamviz.teaching.grading import check_names

LOOP = CORRECT.replace(
    "    n = 3 + 2 * k\n    d, alpha", "    while True:\n        pass\n    n = 3 + 2 * k\n    d, alpha"
)


def class_folder(tmp_path):
    """20 submissions: 6 correct, the habits, the bugs, one that loops forever, beside a helper."""
    folder = tmp_path / "class"
    folder.mkdir()
    for i in range(6):
        student_file(folder, source=CORRECT).rename(folder / f"correct_{i}.py")
    names = [n for n in [*HABITS, *BUGS] if n != "stale_sequential_innovation"][:13]  # that one needs SEQUENTIAL
    for name in names:
        student_file(folder, name)
    (folder / "zz_loops.py").write_text(LOOP)
    (folder / "helper.py").write_text("def rot():\n    pass\n")  # not a submission
    return folder, names


def test_a_folder_of_twenty_with_one_infinite_loop(tmp_path):
    folder, names = class_folder(tmp_path)
    result = slamviz("check", str(folder), "--timeout", "2", "--json")
    assert result.returncode == 1, result.stderr
    report = json.loads(result.stdout)
    verdicts = {s["student"].rsplit("/", 1)[1]: s for s in report["submissions"]}
    assert len(verdicts) == 20 and "helper.py" not in verdicts
    assert verdicts["zz_loops.py"]["verdict"] == "timed out"
    assert verdicts["zz_loops.py"]["failing_functions"] == ["predict"]
    timeout = next(f for f in verdicts["zz_loops.py"]["findings"] if f["check"] == "timeout")
    assert "did not return within 2 s" in timeout["message"]
    for i in range(6):
        assert verdicts[f"correct_{i}.py"]["verdict"] == "passed"
    for habit in HABITS:
        assert verdicts[f"student_{habit}.py"]["verdict"] == "passed", habit
    for bug in set(names) - set(HABITS):
        assert verdicts[f"student_{bug}.py"]["verdict"] == "failed", bug
    assert report["verdicts"] == {"passed": 6 + len(HABITS), "failed": 13 - len(HABITS), "timed out": 1}


def test_the_text_table_names_each_submission_and_its_failing_functions(tmp_path):
    folder = tmp_path / "two"
    folder.mkdir()
    good, bad = student_file(folder), student_file(folder, "noise_not_rotated")
    result = slamviz("check", str(good), str(bad))
    assert result.returncode == 1
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["submission", "verdict", "failing", "functions"]
    assert lines[1].split() == [str(good), "passed"]
    assert lines[2].split() == [str(bad), "failed", "predict"]
    assert lines[-1] == "2 submissions: 1 passed, 1 failed"


def test_gradescope_results_have_one_test_per_check_and_the_same_maximum_for_everyone(tmp_path):
    for name, score in ((None, 22.0), ("predict_wrong_shape", 15.0), ("diagonal_combination", 22.0)):
        result = slamviz("check", str(student_file(tmp_path, name)), "--format", "gradescope")
        assert result.returncode == (1 if name == "predict_wrong_shape" else 0)
        out = json.loads(result.stdout)
        assert [t["name"] for t in out["tests"]] == [f"{f}: {c}" for f, c in check_names()]
        assert all(t["max_score"] == 1.0 and t["visibility"] == "visible" for t in out["tests"])
        assert out["score"] == score == sum(t["score"] for t in out["tests"])
    assert "note, init_landmarks: " in out["output"] and "uses only the diagonals" in out["output"]
    shape = slamviz("check", str(student_file(tmp_path, "predict_wrong_shape")), "--format", "gradescope")
    skipped = [t for t in json.loads(shape.stdout)["tests"] if t["name"].startswith("predict") and t["score"] == 0]
    assert len(skipped) == 7 and skipped[1]["output"].startswith("not run: return value 2 has shape")


def test_gradescope_takes_one_submission(tmp_path):
    result = slamviz(
        "check", str(student_file(tmp_path)), str(student_file(tmp_path, "prints")), "--format", "gradescope"
    )
    assert result.returncode == 2 and "grades one submission, a file or the student's folder (given 2)" in result.stderr


def broken_submissions(root):
    """One student folder of each kind that must not stop a class: (name, what its grade must say)."""
    kinds = {
        "no_functions": ({"notes.txt": "todo\n", "helpers.py": "def predict_pose():\n    pass\n"},
                         "found no Python file defining predict and update"),
        "backup_copy": ({"ekf_slam.py": CORRECT, "ekf_slam_old.py": CORRECT}, None),
        "two_unnamed": ({"mine.py": CORRECT, "copy.py": CORRECT}, "2 files define predict and update"),
        "import_error": ({"ekf_slam.py": "import numpy as np\n1 / 0\n" + CORRECT}, "ZeroDivisionError"),
        "endless_loop": ({"ekf_slam.py": LOOP}, "did not return within 2 s"),
        "numpy1_only": ({"ekf_slam.py": student_file(root, "numpy1_scalar").read_text()}, "numpy 2 converts"),
    }
    for name, (files, _) in kinds.items():
        (root / name).mkdir()
        for file, text in files.items():
            (root / name / file).write_text(text)
    return {name: says for name, (_, says) in kinds.items()}


GRADESCOPE_TEST = {"name", "score", "max_score", "status", "output", "visibility"}


@pytest.mark.slow  # 40 workers: about 24 s on 2 cores
def test_a_class_of_forty_with_six_broken_submissions_is_graded_in_one_run(tmp_path):
    broken = broken_submissions(tmp_path)
    for i in range(34):
        (tmp_path / f"student_{i:02d}").mkdir()
        (tmp_path / f"student_{i:02d}" / "ekf_slam.py").write_text(CORRECT)
    folders = sorted(str(p) for p in tmp_path.iterdir() if p.is_dir())
    result = slamviz("check", *folders, "--timeout", "2", "--json")
    assert result.returncode == 1, result.stderr
    rows = json.loads(result.stdout)["submissions"]
    by_folder = {}
    for row in rows:
        by_folder.setdefault(row["student"][len(str(tmp_path)) + 1 :].split("/")[0], []).append(row)
    assert len(by_folder) == 40  # every student has a row
    assert {r["verdict"] for name in by_folder if name.startswith("student_") for r in by_folder[name]} == {"passed"}
    assert by_folder["no_functions"][0]["verdict"] == "no course functions"
    assert "helpers.py defines none" in by_folder["no_functions"][0]["findings"][0]["message"]
    assert [r["verdict"] for r in by_folder["endless_loop"]] == ["timed out"]
    for name in ("import_error", "numpy1_only"):
        assert [r["verdict"] for r in by_folder[name]] == ["failed"], name


def test_the_gradescope_recipe_writes_a_valid_results_json_for_every_broken_kind(tmp_path):
    broken = broken_submissions(tmp_path)
    for name, says in broken.items():
        autograder = tmp_path / "autograder" / name
        (autograder / "results").mkdir(parents=True)
        results = autograder / "results" / "results.json"
        slamviz("check", str(tmp_path / name), "--format", "gradescope", "--timeout", "2", "-o", str(results))
        out = json.loads(results.read_text())
        assert isinstance(out["score"], float) and isinstance(out["output"], str), name
        assert [t["name"] for t in out["tests"]] == [f"{f}: {c}" for f, c in check_names()], name
        for test in out["tests"]:
            assert set(test) == GRADESCOPE_TEST and test["status"] in ("passed", "failed"), (name, test)
            assert test["max_score"] == 1.0 and test["score"] in (0.0, 1.0)
        assert out["score"] == sum(t["score"] for t in out["tests"])
        if says is None:  # the backup copy: ekf_slam.py graded, and the student told so
            assert out["score"] == float(sum(len(suite.CHECKS) for suite in SUITES)) and "graded ekf_slam.py, one of 2 files" in out["output"]
        else:
            assert out["score"] < 22.0 and says in results.read_text(), name


def test_o_writes_the_file_whole_or_not_at_all(tmp_path):
    report = tmp_path / "report.txt"
    report.write_text("the previous report\n")
    missing = slamviz("check", str(tmp_path / "absent.py"), "-o", str(report))
    assert missing.returncode == 2 and report.read_text() == "the previous report\n"
    done = slamviz("check", str(student_file(tmp_path)), "-o", str(report))
    assert done.returncode == 0 and done.stdout == ""
    assert report.read_text().splitlines()[-1].endswith(": all 22 checks passed")


def test_ctrl_c_ends_a_class_at_once_and_leaves_no_student_running(tmp_path):
    """Ctrl-C while submissions are graded (each predict call sleeps 4 s, under a 10 s limit): the
    grades under way end at once, their students' processes killed, none left to finish its calls."""
    slow = CORRECT.replace("    n = 3 + 2 * k\n", "    n = 3 + 2 * k\n    __import__('time').sleep(4)\n", 1)
    folders = [tmp_path / f"student{i}" for i in range(4)]
    for folder in folders:
        folder.mkdir()
        (folder / "ekf_slam.py").write_text(slow)
    code = ("import sys\nfrom slamviz.cli import main\n"
            f"sys.exit(main(['check', *{[str(f) for f in folders]!r}, '--timeout', '10', '--workers', '2']))\n")
    with foreground(code) as grading:
        deadline = time.monotonic() + 60
        while not _running(tmp_path) and time.monotonic() < deadline:  # a student's worker has started
            time.sleep(0.1)
        time.sleep(1.0)  # its import done, a predict call sleeping
        stderr, took = signal_group(grading, signal.SIGINT)
    assert (grading.returncode, stderr) == (130, "slamviz: interrupted\n")
    assert took < 3
    assert _running(tmp_path) == []


def _running(folder: Path) -> list[int]:
    """The processes whose command line names a file under ``folder`` (a student's worker)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        with contextlib.suppress(OSError):
            if str(folder) in cmdline.read_bytes().decode(errors="replace"):
                found.append(int(cmdline.parent.name))
    return found


def test_the_class_table_fits_long_names(tmp_path):
    folder = tmp_path / ("a_rather_long_folder_name_for_one_student_" * 2)
    folder.mkdir()
    good, bad = student_file(folder), student_file(folder, "noise_not_rotated")
    lines = slamviz("check", str(good), str(bad)).stdout.splitlines()
    column = lines[0].index("verdict")
    assert [line[column:].split()[0] for line in lines[1:3]] == ["passed", "failed"]


def test_the_class_table_aligns_names_by_the_columns_a_terminal_gives_them(tmp_path):
    """Padding counted characters: a CJK name (two columns a character) or a combining accent (none)
    pushed its row's verdict off the column. A tab in a name, no glyph at all, is shown as ?."""
    names = {"王小明": -3, "Jose\u0301": 1, "tab\there": 0}  # where the verdict stands, in characters, against its column
    for name in names:
        (tmp_path / name).mkdir()
        student_file(tmp_path / name)
    lines = slamviz("check", *(str(tmp_path / name) for name in names)).stdout.splitlines()
    column = lines[0].index("verdict")
    rows = {name: next(line for line in lines[1:] if f"/{name.replace(chr(9), '?')}/" in line) for name in names}
    assert {name: row.index("passed") - column for name, row in rows.items()} == names, lines


def test_an_unreadable_submission_is_a_row_of_its_own_and_exit_2(tmp_path):
    folder = tmp_path / "class"
    folder.mkdir()
    good = student_file(folder)
    (folder / "lost.py").symlink_to(tmp_path / "nowhere.py")  # unreadable even by root
    result = slamviz("check", str(folder), "--json")
    assert result.returncode == 2
    rows = {Path(s["student"]).name: s for s in json.loads(result.stdout)["submissions"]}
    assert rows[good.name]["verdict"] == "passed"
    lost = rows["lost.py"]
    assert lost["verdict"] == "error" and "cannot read it (No such file or directory)" in lost["error"]
    alone = slamviz("check", str(folder / "lost.py"))
    assert alone.returncode == 2 and alone.stderr.count("\n") == 1 and "cannot read it" in alone.stderr


def test_a_fault_in_slamvizs_own_check_ends_that_functions_checks_alone_and_gives_no_verdict(tmp_path, monkeypatch):
    """A check that raises (a contributor's bug, not the student's): that function's checks stop,
    the others run and are kept, and the submission gets no verdict (error) instead of a false one."""
    from slamviz.teaching.check import predict
    from slamviz.teaching.grading import grade
    from students import student_file

    def broken(student, setting):
        raise ZeroDivisionError("a check's own arithmetic")
        yield

    monkeypatch.setattr(predict, "checks", broken)
    report = grade(student_file(tmp_path), timeout=20.0)
    assert report.verdict == "error"
    assert "could not finish its checks of predict: ZeroDivisionError" in report.error and "not in the file" in report.error
    checked = {f.function for f in report.findings}
    assert {"warp2pi", "init_landmarks", "update"} <= checked and "predict" not in checked
    assert all(f.passed for f in report.findings)


def test_a_students_failure_outside_a_call_is_still_the_students_not_a_fault_of_slamviz(tmp_path, monkeypatch):
    """Only slamviz's own exceptions become CheckFault: a StudentFailure escaping a suite (a worker
    lost between calls) keeps its path, the student's finding and verdict."""
    from slamviz.teaching.check import predict
    from slamviz.teaching.grading import grade
    from slamviz.teaching.student import StudentFailure
    from students import student_file

    def lost(student, setting):
        raise StudentFailure("predict", "did not return within 1 s (stopped)", timed_out=True)
        yield

    monkeypatch.setattr(predict, "checks", lost)
    report = grade(student_file(tmp_path), timeout=20.0)
    assert report.error == "" and report.verdict == "timed out"
    assert [(f.function, f.check) for f in report.findings] == [("import", "timeout")]
