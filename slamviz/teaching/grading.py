"""Grading submissions: find them, check each with its own worker process, summarise a class.

A submission is a Python file defining the course's ``predict`` and ``update`` (and the other
two); a folder holds any number of them, beside helper modules, which are not submissions. A
folder that holds none is a submission too, graded 0 with what it does hold, so that one empty
or misnamed submission never stops a class. One student's folder (``grade`` of a folder: the
autograder's) with several candidates is graded by ``ekf_slam.py``, the handout's name, if one
of them has it.
"""

from __future__ import annotations

import logging
import os
import re
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from itertools import repeat
from pathlib import Path

from slamviz.core.models.course import Sigmas
from slamviz.errors import SlamvizError
from slamviz.studies.pool import LOCAL, Executor, parallel_map
from slamviz.teaching.check import SUITES, CheckFault, Finding, check_student
from slamviz.teaching.student import StudentFailure, StudentFilter

DEFINES = re.compile(r"^def (warp2pi|init_landmarks|predict|update)\s*\(", re.MULTILINE)
HANDOUT_NAME = "ekf_slam.py"  # the file the course hands out and students fill in
#: (function, check) of the findings that stop every check: a folder with no file to grade, or
#: with several and none named HANDOUT_NAME.
NO_FILE, SEVERAL_FILES = ("files", "course functions"), ("files", "which file")
VERDICTS = {NO_FILE: "no course functions", SEVERAL_FILES: "several files"}
#: The checks whose failure ends the other checks of their function (or, of "import" and "files", every check).
STOPS = ("call", "timeout", "import", NO_FILE[1], SEVERAL_FILES[1])
LOG = logging.getLogger(__name__)  # -v: how many submissions are graded at once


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
        """passed, failed, timed out (a call did not return in time), no course functions, several
        files (a folder without one to grade) or error."""
        if self.error:
            return "error"
        for finding in self.failed:
            if (finding.function, finding.check) in VERDICTS:
                return VERDICTS[finding.function, finding.check]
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
    """The files named, and the submissions in the folders named (sorted; a folder holding none is
    one, which ``grade`` reports); a ``SlamvizError`` for a path that does not exist."""
    found: list[Path] = []
    for given in map(Path, paths):
        if given.is_dir():
            found += candidates(given) or [given]
        elif given.is_file() or given.is_symlink():  # a dangling link: a submission that cannot be read
            found.append(given)
        else:
            raise SlamvizError(f"{given}: expected a Python file or a folder of them, found no such file")
    return list(dict.fromkeys(found))


def candidates(folder: Path) -> list[Path]:
    """The Python files below ``folder`` that define ``predict`` and ``update``, and those that
    cannot be read (each a submission ``grade`` reports as unreadable, never skipped), sorted."""
    files, closed = _walk(folder)
    python = [p for p in files if p.suffix == ".py"]
    return sorted([*closed, *(p for p in python if _unreadable(p) or {"predict", "update"} <= _defined(p))])


def _walk(folder: Path) -> tuple[list[Path], list[Path]]:
    """The files below ``folder``, and the folders below it that cannot be entered (``rglob``
    skips those silently: a submission would vanish from the class)."""
    files: list[Path] = []
    closed: list[Path] = []
    for root, _, names in os.walk(folder, onerror=lambda exc: closed.append(Path(exc.filename))):
        files += [Path(root) / name for name in names]
    return files, [p for p in closed if p != folder]


def _defined(path: Path) -> set[str]:
    """Which of the course's functions ``path`` defines at its top level."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return set()
    return {m.group(1) for m in DEFINES.finditer(text)}


def _unreadable(path: Path) -> str:
    """Why ``path`` cannot be read as a file, or listed as a folder ("" when it can)."""
    try:
        with os.scandir(path) if path.is_dir() else path.open("rb"):
            return ""
    except OSError as exc:
        return exc.strerror or type(exc).__name__


def grade(
    path: Path, timeout: float, sigmas: Sigmas = Sigmas(), python: str | None = None,
    poll: Callable[[], None] | None = None,
) -> Report:
    """``check_student`` of one file in its worker (of a folder: of its one candidate, or of the
    candidate named ``HANDOUT_NAME``); an import that fails is one failed finding, and so is a
    folder without a file to grade. ``poll`` is called while the worker is awaited (it may raise)."""
    if why := _unreadable(path):  # bad input, not the student's code: a row saying so, exit 2
        return Report(str(path), error=f"{path}: cannot read it ({why})")
    if not path.is_dir():
        return _graded(path, timeout, sigmas, python, poll)
    found = candidates(path)
    named = [p for p in found if p.name == HANDOUT_NAME]
    if len(found) == 1 or len(named) == 1:
        chosen = found[0] if len(found) == 1 else named[0]
        report = _graded(chosen, timeout, sigmas, python, poll)
        if len(found) > 1:
            others = ", ".join(str(p.relative_to(path)) for p in found if p != chosen)
            message = (f"graded {chosen.relative_to(path)}, one of {len(found)} files defining predict and update "
                       f"(also: {others})")
            report = replace(report, findings=(Finding(*SEVERAL_FILES, True, message, note=True), *report.findings))
        return report
    if found:
        listed = ", ".join(str(p.relative_to(path)) for p in found)
        message = f"{len(found)} files define predict and update ({listed}) and none is named {HANDOUT_NAME}"
        failed = Finding(*SEVERAL_FILES, False, message, f"keep one, or name the one to grade {HANDOUT_NAME}")
    else:
        message = f"found no Python file defining predict and update in {path} ({_contents(path)})"
        hint = f"the course's functions are def warp2pi, init_landmarks, predict and update, in {HANDOUT_NAME}"
        failed = Finding(*NO_FILE, False, message, hint)
    return Report(str(path), (failed,))


def _contents(folder: Path, shown: int = 5) -> str:
    """What ``folder`` holds, for a student told it holds no submission: its Python files and the
    course functions each defines."""
    everything = _walk(folder)[0]
    files = sorted(p for p in everything if p.suffix == ".py")
    if not files:
        others = sorted(p.name for p in everything if p.is_file())
        return f"no .py file; {len(others)} other files" + (f": {', '.join(others[:shown])}" if others else "")
    parts = [f"{p.relative_to(folder)} defines {', '.join(sorted(_defined(p))) or 'none'}" for p in files[:shown]]
    return "; ".join(parts) + (f"; and {len(files) - shown} more .py files" if len(files) > shown else "")


def _graded(path: Path, timeout: float, sigmas: Sigmas, python: str | None, poll: Callable[[], None] | None) -> Report:
    """``check_student`` of the file ``path`` in its worker (under ``python``, else slamviz's own)."""
    with StudentFilter(path, timeout, python, poll) as student:
        try:
            student.start()
            findings = check_student(student, sigmas)
        except StudentFailure as failure:
            hint = failure.hint or ("the traceback below is from your file" if failure.details else "")
            check = "timeout" if failure.timed_out else "import"
            findings = (Finding("import", check, False, failure.message, hint, failure.details),)
        except CheckFault as fault:  # no verdict; what was checked is kept
            return Report(str(path), fault.findings, student.output(), error=str(fault))
        except SlamvizError as exc:
            return Report(str(path), output=student.output(), error=str(exc))
        return Report(str(path), findings, student.output())


def grade_all(
    paths: list[Path],
    timeout: float,
    workers: int | None = None,
    sigmas: Sigmas = Sigmas(),
    executor: Executor = LOCAL,
    python: str | None = None,
) -> Iterator[Report]:
    """``grade`` of every path, in the order given: locally ``workers`` at a time (each student's
    code in its own process, under ``python``; these threads only wait on them), or as tasks on a
    cluster's ``executor``."""
    if executor.scheme != "local":
        yield from parallel_map(grade, paths, repeat(timeout), repeat(sigmas), repeat(python), executor=executor)
        return
    workers = workers or os.cpu_count() or 1
    LOG.info("grades on local: %d submissions at once, each in a process of its own", workers)
    abandoned = threading.Event()

    def poll() -> None:
        if abandoned.is_set():
            raise Abandoned

    with ThreadPoolExecutor(max_workers=workers) as pool:
        try:
            yield from pool.map(lambda p: grade(p, timeout, sigmas, python, poll), paths)
        except BaseException:  # Ctrl-C, a stop, or the caller done early: the grades under way
            abandoned.set()  # end at their next wait, their workers killed, instead of running on
            pool.shutdown(wait=False, cancel_futures=True)
            raise


class Abandoned(BaseException):
    """The class's grading stopped: a grade under way ends (no check's ``except`` catches it)."""


def check_names() -> list[tuple[str, str]]:
    """(function, check) of every check in the course's setting, in order: the tests of a grade."""
    return [(suite.FUNCTION, name) for suite in SUITES for name in suite.CHECKS]
