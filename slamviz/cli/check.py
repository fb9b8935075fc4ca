"""``slamviz check STUDENT.py ...``: a student's course functions run on generated cases, one line
per check; many submissions (or folders of them) graded at once into one table."""

from __future__ import annotations

import argparse
import json
import sys
import unicodedata
from collections import Counter
from dataclasses import asdict
from pathlib import Path

from slamviz.cli.options import add_executor_options, add_python_option
from slamviz.cli.values import path, timeout_seconds
from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import write_texts_atomic
from slamviz.sinks.console import Progress
from slamviz.teaching.check import Finding
from slamviz.teaching.gradescope import results
from slamviz.teaching.grading import Report, grade_all, submissions
from slamviz.teaching.student import DEFAULT_TIMEOUT, IMPORT_CALLS

INDENT = " " * 22
SHOWN_OUTPUT = 5  # lines of the student's own output shown under a single report
WIDTH = 40  # the class table's submission column, at least
EXIT = {"passed": 0, "failed": 1, "timed out": 1, "no course functions": 1, "several files": 1, "error": 2}


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "check",
        help=help,
        description="Import each STUDENT.py in a process of its own, run its course functions on small "
        "fixed cases and report, per function, shape errors, exceptions (with your traceback), "
        "asymmetric or non-PSD covariances, unwrapped bearings, and Jacobians (inferred from your "
        "outputs) that disagree with finite differences of the model, naming the entry. Functions are "
        "probed in the course's own setting (k = 6 landmarks, diagonal noise, one angle at a time, "
        "bearings as far from +-pi as the course's data) for the verdict; what fails only with another k, "
        "correlated covariances, bearings near +-pi or arrays is a note, not a "
        "FAIL. Exit code 0 when every check of every submission passes, 1 when one fails, times out or "
        "holds no file to grade, 2 when a submission cannot be graded here (a package it imports is missing).",
    )
    parser.add_argument(
        "students",
        nargs="+",
        metavar="STUDENT.py",
        help="Python files defining the course's functions, or folders: every .py below a folder "
        "that defines predict and update is a submission (its other files are its helpers); a folder "
        "with none is one too, graded 0 with what it holds",
    )
    parser.add_argument(
        "--timeout",
        type=timeout_seconds,
        default=DEFAULT_TIMEOUT,
        metavar="S",
        help=f"seconds one call of a student function may take before it is stopped and reported "
        f"(default %(default)s; importing the file may take {IMPORT_CALLS} times as long)",
    )
    add_executor_options(parser, "submissions checked at once (default: one per core)")
    add_python_option(parser)
    parser.add_argument(
        "--format",
        dest="output_format",
        choices=("text", "json", "gradescope"),
        default="text",
        help="text (default); json: one object, {\"submissions\": [...], \"verdicts\": ..., \"passed\": ...}, "
        "for one submission or many; gradescope: Gradescope's results.json for one submission (a file, or "
        "the student's folder: its one file defining predict and update, or ekf_slam.py among several), "
        "one test per check, written whatever happens (a missing function or file, an import error, a "
        "timeout: every test 0, saying why)",
    )
    parser.add_argument(
        "--json", action="store_const", const="json", dest="output_format", help="the same as --format json"
    )
    parser.add_argument(
        "-o", "--output", type=path, metavar="FILE",
        help="write the report to FILE (atomically: a reader never sees half of it) instead of stdout, "
        "e.g. /autograder/results/results.json",
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    gradescope = args.output_format == "gradescope"
    if gradescope and len(args.students) != 1:
        raise SlamvizError(
            f"check: --format gradescope grades one submission, a file or the student's folder (given "
            f"{len(args.students)}); Gradescope runs the autograder once per student"
        )
    paths = [Path(args.students[0])] if gradescope else submissions(args.students)
    if gradescope and not paths[0].exists():
        raise SlamvizError(f"{paths[0]}: expected a Python file or a folder, found no such file")
    table = len(paths) > 1 and args.output_format == "text"
    width = max([WIDTH, *(_columns(_shown(str(p))) for p in paths)])
    stream = table and args.output is None  # the class table's rows as they come, on stdout
    if stream:
        print(_header(width), flush=True)
    reports = []
    with Progress(len(paths), "submissions") as bar:
        for report in grade_all(paths, args.timeout, args.workers, executor=args.executor, python=args.python):
            reports.append(report)
            if stream:
                bar.erase()  # the row, not after the bar where both streams are this terminal
                print(_row(report, width), flush=True)
            bar.update()
    text = _text(args.output_format, reports, width, rows=table and not stream)
    if args.output is None:
        sys.stdout.write(text)
    else:
        write_texts_atomic({args.output: text})
    return max(EXIT[r.verdict] for r in reports)


def _text(output_format: str, reports: list[Report], width: int, rows: bool) -> str:
    """The whole report in ``output_format`` (the class table's ``rows`` too, when not streamed)."""
    if output_format == "gradescope":
        return json.dumps(results(reports[0]), indent=1, allow_nan=False) + "\n"
    if output_format == "json":
        return json.dumps({"submissions": [_json(r) for r in reports], **_counts(reports)}, allow_nan=False) + "\n"
    if len(reports) == 1:
        return _single(reports[0]) + "\n"
    lines = [_header(width), *(_row(r, width) for r in reports)] if rows else []
    counts = _counts(reports)["verdicts"]
    lines.append(f"{len(reports)} submissions: " + ", ".join(f"{n} {verdict}" for verdict, n in counts.items()))
    return "\n".join(lines) + "\n"


def _single(report: Report) -> str:
    """Every finding, then the closing line and what the student's code printed (apart)."""
    if report.error:
        raise SlamvizError(report.error)
    lines = [_line(f) for f in report.findings]
    passed, failed, not_run = report.tally
    notes = sum(f.note for f in report.findings)
    noted = f" ({notes} note{'s' * (notes > 1)})" if notes else ""
    if report.failed:
        counts = [f"{failed} failed"] * bool(failed) + [f"{not_run} did not run (a call failed first)"] * bool(not_run)
        lines.append(f"{report.path}: {passed} of {passed + failed + not_run} checks passed, {', '.join(counts)}{noted}")
    else:
        lines.append(f"{report.path}: all {passed} checks passed{noted}")
    printed = report.output.splitlines()
    if printed:
        lines.append(f"{report.path} printed {len(printed)} lines while it was checked; the first:")
        lines += [f"  | {line[:200]}" for line in printed[:SHOWN_OUTPUT]]
    return "\n".join(lines)


def _line(finding: Finding) -> str:
    """'function: ok    message', or FAIL (note) with the check's name, its hint and traceback indented below."""
    head = f"{finding.function + ':':<16}{finding.status:<6}"
    if finding.passed and not finding.note:
        return head + finding.message
    lines = [f"{head}{finding.check}: {finding.message}"]
    if finding.hint:
        lines.append(f"{INDENT}hint: {finding.hint}")
    lines += [INDENT + line for line in finding.details.splitlines()]
    return "\n".join(lines)


def _header(width: int) -> str:
    return f"{'submission':<{width}} {'verdict':<19} failing functions"


def _shown(path: str) -> str:
    """``path`` as a table's cell shows it: a character that is no glyph (a tab, a newline) as ?."""
    return "".join(c if c.isprintable() else "?" for c in path)


def _columns(text: str) -> int:
    """The terminal columns ``text`` takes: two for a wide character (CJK), none for a combining mark."""
    return sum(0 if unicodedata.combining(c) else 2 if unicodedata.east_asian_width(c) in "WF" else 1 for c in text)


def _row(report: Report, width: int) -> str:
    """One line of the class table: file, verdict, failing functions (or why it was not graded)."""
    stop = next((f.message for f in report.failed if f.function == "files"), "")
    detail = report.error or stop or ", ".join(report.failing_functions)
    shown = _shown(report.path)
    return f"{shown}{' ' * (width - _columns(shown))} {report.verdict:<19} {detail}"


def _json(report: Report) -> dict:
    return {
        "student": report.path,
        "verdict": report.verdict,
        "passed": report.verdict == "passed",
        "error": report.error,
        "checks": sum(report.tally),
        "checks_passed": report.tally[0],
        "failed": report.tally[1],
        "not_run": report.tally[2],
        "failing_functions": report.failing_functions,
        "findings": [asdict(f) for f in report.findings],
        "output_lines": len(report.output.splitlines()),
    }


def _counts(reports: list[Report]) -> dict:
    """How many submissions got each verdict (in the order first met), and whether all passed."""
    verdicts = dict(Counter(report.verdict for report in reports))
    return {"verdicts": verdicts, "passed": verdicts.get("passed", 0) == len(reports)}
