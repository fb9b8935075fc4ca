"""A check's result (``Finding``) and the guarded call of a student's function that turns a
raise or a wrong shape into one."""

from __future__ import annotations

from dataclasses import dataclass

from slamviz.teaching.student import StudentFailure, StudentFilter

RETURNS = {
    "warp2pi": "the wrapped angle, or an array of them of the input's shape",
    "init_landmarks": "k, landmarks (2k, 1) and landmark_cov (2k, 2k)",
    "predict": "X_pre (3+2k, 1) and P_pre (3+2k, 3+2k)",
    "update": "X (3+2k, 1) and P (3+2k, 3+2k)",
}


@dataclass(frozen=True)
class Finding:
    """One check of one student function: what was checked, whether it passed, where to look."""

    function: str
    check: str
    passed: bool
    message: str
    hint: str = ""
    details: str = ""  # the student's traceback when their code raised
    note: bool = False  # passed in the course's setting; ``message`` says what differs outside it

    @property
    def status(self) -> str:
        return "note" if self.note else "ok" if self.passed else "FAIL"


class CallFailed(Exception):
    """Raised by ``call``: ends one function's checks with ``finding``."""

    def __init__(self, finding: Finding, failure: StudentFailure) -> None:
        super().__init__(finding.message)
        self.finding, self.failure = finding, failure


def call(student: StudentFilter, function: str, case: str, *args: object, shapes: tuple) -> object:
    """``student.call``; a ``StudentFailure`` becomes the function's failed ``call`` finding."""
    try:
        return student.call(function, *args, shapes=shapes)
    except StudentFailure as failure:
        hint = failure.hint or (
            "the traceback below is from your file"
            if failure.details
            else f"{function} must return {RETURNS[function]}, all finite"
        )
        message = f"{failure.message} (case: {case}); the other {function} checks were skipped"
        check = "timeout" if failure.timed_out else "call"
        raise CallFailed(Finding(function, check, False, message, hint, failure.details), failure) from None


def finding(function: str, check: str, problems: list[str], ok: str, hint: str) -> Finding:
    """Passed with the message ``ok`` when there are no problems, else failed naming them."""
    if not problems:
        return Finding(function, check, True, ok)
    shown = "; ".join(problems[:3]) + (f"; and {len(problems) - 3} more" if len(problems) > 3 else "")
    return Finding(function, check, False, shown, hint)
