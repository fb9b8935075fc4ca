"""The settings beyond the course's a passing function is probed in, and the notes its failures
there become (``slamviz.teaching.check``: a note names what differs, never a FAIL)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from slamviz.teaching.check.findings import CallFailed, Finding
from slamviz.teaching.check.probes import OTHER_K, Setting
from slamviz.teaching.student import StudentFilter

Checks = Callable[[StudentFilter, Setting], Iterable[Finding]]


def beyond(course: Setting) -> tuple[Setting, ...]:
    """The settings beyond the course's a passing function is probed in, one difference each."""
    sigmas, pose = course.sigmas, course.pose_sigmas
    return (
        Setting(sigmas, pose, k=OTHER_K),
        Setting(sigmas, pose, correlated=True),
        Setting(sigmas, pose, bearings_near_pi=True),
    )


def notes_beyond(checks: Checks) -> Callable[[StudentFilter, Setting], list[Finding]]:
    """A suite's ``notes``: its ``checks`` failures in each setting ``beyond`` the course's, each
    as a note saying what differs (never a FAIL: the course's own calls were exact)."""
    return lambda student, course: _notes(checks, student, course)


def _notes(checks: Checks, student: StudentFilter, course: Setting) -> list[Finding]:
    notes = []
    for general in beyond(course):
        try:
            failed = [f for f in checks(student, general) if not f.passed]
        except CallFailed as stop:
            failure = stop.failure
            notes.append(
                Finding(
                    stop.finding.function,
                    "outside the course",
                    True,
                    f"{general.differs()}, it {failure.message}: exact for the course's own calls",
                    details=failure.details,
                    note=True,
                )
            )
            continue
        if failed:
            first = failed[0]
            more = f" (and {len(failed) - 1} more checks)" if len(failed) > 1 else ""
            notes.append(
                Finding(
                    first.function,
                    "outside the course",
                    True,
                    f"{general.differs()}, {first.check}: {first.message}{more}; exact for the course's own calls",
                    first.hint,
                    note=True,
                )
            )
    return notes
