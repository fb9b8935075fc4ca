"""A whole class at once: many submissions in parallel, each with its time limit, a table, JSON,
and Gradescope's results.json."""

from __future__ import annotations

import json

from conftest import slamviz
from students import BUGS, CORRECT, HABITS, student_file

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
    assert result.returncode == 2 and "grades one submission (found 2)" in result.stderr
