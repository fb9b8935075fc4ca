"""``slamviz check STUDENT.py``: run a student's course functions on generated cases, one line per check."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from dataclasses import asdict

from slamviz.teaching.check import Finding, check_student
from slamviz.teaching.student import load_student

INDENT = " " * 22


def add_parser(sub: argparse._SubParsersAction, help: str | None = None) -> None:
    parser = sub.add_parser(
        "check",
        help=help,
        description="Import STUDENT.py, run its course functions on small fixed cases and report, "
        "per function, shape errors, exceptions (with your traceback), asymmetric or non-PSD "
        "covariances, unwrapped bearings, and Jacobians (inferred from your outputs) that disagree "
        "with finite differences of the model, naming the entry. Exit code 0 when every check "
        "passes, 1 otherwise.",
    )
    parser.add_argument("student", metavar="STUDENT.py", help="a Python file defining the course's functions")
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object on stdout and nothing else"
    )
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    with contextlib.redirect_stdout(sys.stderr):  # whatever the student's code prints stays off the report
        findings = check_student(load_student(args.student))
    failed = sum(not f.passed for f in findings)
    if args.json:
        out = {
            "student": args.student,
            "passed": failed == 0,
            "checks": len(findings),
            "failed": failed,
            "findings": [asdict(f) for f in findings],
        }
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        print("\n".join(_line(f) for f in findings))
        if failed:
            print(f"{args.student}: {failed} of {len(findings)} checks failed")
        else:
            print(f"{args.student}: all {len(findings)} checks passed")
    return 1 if failed else 0


def _line(finding: Finding) -> str:
    """'function: ok    message', or FAIL with the check's name, its hint and traceback indented below."""
    head = f"{finding.function + ':':<16}{'ok' if finding.passed else 'FAIL':<6}"
    if finding.passed:
        return head + finding.message
    lines = [f"{head}{finding.check}: {finding.message}"]
    if finding.hint:
        lines.append(f"{INDENT}hint: {finding.hint}")
    lines += [INDENT + line for line in finding.details.splitlines()]
    return "\n".join(lines)
