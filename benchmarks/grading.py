"""Grading a class a teacher can trust: the test students' verdicts against what each one is.

The corpus is the tests' students (``tests/students.py``, written for slamviz, each with one
habit of real submissions or one planted bug): correct filters (batch, sequential, every habit
that is right for the course, warp2pi under the names students give it) and buggy ones, each
with the (function, check) its bug must be reported as first. Every student is graded as
``slamviz check`` grades a class. Printed: the confusion table (correct or bug x pass or fail),
each false FAIL with its first finding, and each bug whose first failing line names another
function or check than its cause.

Goals: 0 false FAILs; every bug caught and named first by its function and cause.

    python benchmarks/grading.py [--load 2] [--json]
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

from busy import benchmark_parser, idle_and_loaded

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from students import corpus  # noqa: E402  (the tests' students, one copy)

from slamviz.teaching.grading import grade_all

TIMEOUT_S = 5.0


def graded() -> dict:
    """Every student of the corpus graded; the confusion table and what went wrong."""
    with tempfile.TemporaryDirectory() as folder:
        students = corpus()
        paths = []
        for name, source, _ in students:
            paths.append(Path(folder) / f"{name}.py")
            paths[-1].write_text(source)
        start = time.perf_counter()
        reports = list(grade_all(paths, TIMEOUT_S))
        seconds = time.perf_counter() - start
    table = {"correct": {"pass": 0, "fail": 0}, "bug": {"pass": 0, "fail": 0}}
    false_fails, misnamed = {}, {}
    for (name, _, cause), report in zip(students, reports):
        failed = report.failed
        table["bug" if cause else "correct"]["fail" if failed else "pass"] += 1
        first = (failed[0].function, failed[0].check) if failed else None
        if cause is None and failed:
            false_fails[name] = f"{first}: {failed[0].message}"
        elif cause is not None and first != cause:
            misnamed[name] = {"expected": cause, "first": first, "message": failed[0].message if failed else ""}
    return {"students": len(students), "table": table, "false_fails": false_fails, "misnamed": misnamed,
            "seconds": seconds}


def main() -> None:
    args = benchmark_parser(__doc__).parse_args()
    result = idle_and_loaded(graded, args.load)
    if args.json:
        print(json.dumps(result))
        return
    idle = result["idle"]
    print(f"{idle['students']} test students graded in {idle['seconds']:.1f} s")
    print(f"{'':10}{'pass':>6}{'fail':>6}")
    for kind, row in idle["table"].items():
        print(f"{kind:10}{row['pass']:>6}{row['fail']:>6}")
    for name, text in idle["false_fails"].items():
        print(f"false FAIL  {name}: {text[:160]}")
    for name, wrong in idle["misnamed"].items():
        print(f"misnamed    {name}: expected {wrong['expected']} first, got {wrong['first']}: {wrong['message'][:120]}")
    bugs = sum(idle["table"]["bug"].values())
    print(f"goals: false FAILs {len(idle['false_fails'])} (goal 0); bugs named first by function and cause "
          f"{bugs - len(idle['misnamed'])} of {bugs} (goal all)")
    for state in (key for key in result if key.startswith("load")):
        print(f"{state}: {result[state]['seconds']:.1f} s, the same verdicts: "
              f"{result[state]['table'] == idle['table'] and result[state]['misnamed'] == idle['misnamed']}")


if __name__ == "__main__":
    main()
