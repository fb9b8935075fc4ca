"""Grading submissions: find them, check each with its own worker process, summarise a class.

A submission is a Python file defining the course's ``predict`` and ``update`` (and the other
two); a folder holds any number of them, beside helper modules, which are not submissions.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import repeat
from pathlib import Path

from slamviz.core.models.course import Sigmas
from slamviz.errors import SlamvizError
from slamviz.studies.pool import LOCAL, Executor, parallel_map
from slamviz.teaching.check import SUITES, Finding, check_student
from slamviz.teaching.student import StudentFailure, StudentFilter

DEFINES = re.compile(r"^def (predict|update)\s*\(", re.MULTILINE)


@dataclass(frozen=True)
class Report:
    """One submission's findings, what its code printed, or why it could not be graded."""

    path: str
    findings: tuple[Finding, ...] = ()
    output: str = ""
    error: str = ""  # not the student's fault (a package missing here): no verdict

    @property
    def failed(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if not f.passed)

    @property
    def verdict(self) -> str:
        """passed, failed, timed out (a call did not return in time) or error."""
        if self.error:
            return "error"
        if any(f.check == "timeout" for f in self.failed):
            return "timed out"
        return "failed" if self.failed else "passed"

    @property
    def tally(self) -> tuple[int, int, int]:
        """Of the checks of a grade (``check_names``): how many passed, failed, and did not run
        (their function's call, or the import, failed first)."""
        names = set(check_names())
        ran = {(f.function, f.check): f.passed for f in self.findings if not f.note and (f.function, f.check) in names}
        passed = sum(ran.values())
        return passed, len(ran) - passed, len(names) - len(ran)

    @property
    def failing_functions(self) -> list[str]:
        return list(dict.fromkeys(f.function for f in self.failed))


def submissions(paths: list[str]) -> list[Path]:
    """The files named, and the submissions in the folders named (sorted); a ``SlamvizError`` for
    a path that is neither, or a folder without one."""
    found: list[Path] = []
    for given in map(Path, paths):
        if given.is_dir():
            inside = sorted(p for p in given.rglob("*.py") if _defines_the_functions(p))
            if not inside:
                raise SlamvizError(f"{given}: found no Python file defining predict and update")
            found += inside
        elif given.is_file():
            found.append(given)
        else:
            raise SlamvizError(f"{given}: expected a Python file or a folder of them, found no such file")
    return list(dict.fromkeys(found))


def _defines_the_functions(path: Path) -> bool:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return False
    return {m.group(1) for m in DEFINES.finditer(text)} == {"predict", "update"}


def grade(path: Path, timeout: float, sigmas: Sigmas = Sigmas()) -> Report:
    """``check_student`` of one file in its worker; an import that fails is one failed finding."""
    with StudentFilter(path, timeout) as student:
        try:
            student.start()
            findings = check_student(student, sigmas)
        except StudentFailure as failure:
            hint = failure.hint or ("the traceback below is from your file" if failure.details else "")
            findings = (Finding("import", "import", False, failure.message, hint, failure.details),)
        except SlamvizError as exc:
            return Report(str(path), output=student.output(), error=str(exc))
        return Report(str(path), findings, student.output())


def grade_all(
    paths: list[Path],
    timeout: float,
    workers: int | None = None,
    sigmas: Sigmas = Sigmas(),
    executor: Executor = LOCAL,
) -> Iterator[Report]:
    """``grade`` of every path, in the order given: locally ``workers`` at a time (each student's
    code in its own process; these threads only wait on them), or as tasks on a cluster's ``executor``."""
    if executor.scheme != "local":
        yield from parallel_map(grade, paths, repeat(timeout), repeat(sigmas), executor=executor)
        return
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        yield from pool.map(lambda p: grade(p, timeout, sigmas), paths)


def check_names() -> list[tuple[str, str]]:
    """(function, check) of every check in the course's setting, in order: the tests of a grade."""
    return [(suite.FUNCTION, name) for suite in SUITES for name in suite.CHECKS]
