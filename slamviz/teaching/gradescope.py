"""A submission's report as Gradescope's ``results.json``: one test per check, notes visible.

Gradescope's autograder reads /autograder/results/results.json with a ``tests`` list; each test
has a name, score, max_score and output (https://gradescope-autograders.readthedocs.io, "Output
format"). Every check of ``grading.check_names`` is one test worth 1, so each student has the same
maximum: a check skipped because its function's call failed scores 0 and says why.
"""

from __future__ import annotations

from slamviz.teaching.check import Finding
from slamviz.teaching.grading import STOPS, Report, check_names
from slamviz.teaching.student import explanation


def results(report: Report) -> dict:
    """The results.json object of ``report``: every test of the grade, whatever happened (a file
    that cannot be imported, a folder without one to grade, a package missing here: each test
    not run, 0, saying why), so that Gradescope always has a grade to show."""
    by_check = {(f.function, f.check): f for f in report.findings if not f.note}
    stopped = {f.function: f for f in report.failed if f.check in STOPS}
    if report.error:  # not the student's doing: every test says so
        everything = Finding("import", "error", False, f"could not be graded here: {report.error}")
    else:
        everything = stopped.get("import") or stopped.get("files")
    tests = []
    for function, check in check_names():
        finding = by_check.get((function, check))
        if finding is None:
            cause = stopped.get(function) or everything
            output = f"not run: {cause.message}" if cause else "not run: an earlier check of this function stopped it"
            tests.append(_test(function, check, False, output + _details(cause)))
        else:
            tests.append(_test(function, check, finding.passed, finding.message + _details(finding)))
    notes = [everything.message + (f" ({everything.hint})" if everything.hint else "")] if everything else []
    notes += [f"note, {f.function}: {f.message}" for f in report.findings if f.note]
    printed = len(report.output.splitlines())
    if printed:
        notes.append(f"your code printed {printed} lines while it was checked (not shown)")
    return {
        "score": float(sum(t["score"] for t in tests)),
        "output": "\n".join(notes),
        "tests": tests,
    }


def _test(function: str, check: str, passed: bool, output: str) -> dict:
    return {
        "name": f"{function}: {check}",
        "score": 1.0 if passed else 0.0,
        "max_score": 1.0,
        "status": "passed" if passed else "failed",
        "output": output,
        "visibility": "visible",
    }


def _details(finding: Finding | None) -> str:
    return "" if finding is None or finding.passed else explanation(finding.hint, finding.details)
