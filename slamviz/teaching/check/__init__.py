"""``slamviz check``: a student's course functions run on small generated cases, compared with docs/model.md.

The student's functions return means and covariances only, so their Jacobians are inferred from
how the outputs answer chosen inputs, then compared entry by entry with central finite differences
of the model (``slamviz.models``):

- predict: P_pre[pose, map] = G P[pose, map] (docs/model.md "Motion"), so G = P_pre[pose, map] C^+ for a
  cross block C of full row rank; with P's pose rows and columns zero, P_pre[pose, pose] is the
  motion noise alone, which must be Rot(theta) R Rot(theta)^T.
- update: with P_pre = eps I the correction is linear and S = Q + O(eps) (docs/model.md "Update"), so
  dX/dz = eps H^T Q^-1: H = Q (dX/dz)^T / eps column by column, and X - X_pre = eps H^T Q^-1 nu gives
  the innovation, hence the student's z_hat. Batch and sequential updates agree to this order.
  Then, at a full P_pre and the student's own z_hat (zero innovation, so sequential equals batch),
  dX/dz must be K = P_pre H^T S^-1 and P = P_pre - K S K^T with the student's own H: the gain and
  covariance formulas are checked apart from H and z_hat, so one bug fails one check.
- init_landmarks: with one nonzero pose (sensor) variance s^2 at a time, a landmark's block is
  s^2 c c^T for the column c of L_p (L_z) (docs/model.md "Landmark initialisation"); probes with two
  variables at once fix the columns' relative signs (the overall sign shows in no covariance).

Each function is probed in the course's own setting first (k = 6, diagonal noise, single angles,
bearings as far from +-pi as the course's data has them): those findings are the verdict. A
function that passes them is probed again in each setting beyond the course (``beyond``: another
k, correlated covariances, measured bearings near +-pi; warp2pi with arrays); what fails only
there is a *note* naming what differs, never a FAIL. A check that matters only beyond the course
reads its case from the setting (the bearing wrapping: a heading near pi in the course, a
bearing across +-pi beyond it), so every rule is this one.

Cases are fixed (no randomness beyond a seeded covariance), so a report is reproducible.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from slamviz.core.models.course import Sigmas
from slamviz.errors import SlamvizError
from slamviz.teaching.check import init_landmarks, predict, update, warp2pi
from slamviz.teaching.check.findings import CallFailed, Finding
from slamviz.teaching.check.probes import Setting
from slamviz.teaching.student import StudentFailure, StudentFilter

__all__ = ["CheckFault", "Finding", "check_student"]

#: The checked functions in the course's order, each a module with ``FUNCTION``, the names of its
#: ``CHECKS``, ``checks(student, setting)`` and ``notes(student, course)`` (``beyond.notes_beyond``
#: for the rule below, or a rule of its own).
SUITES = (warp2pi, init_landmarks, predict, update)


def check_student(student: StudentFilter, sigmas: Sigmas = Sigmas()) -> tuple[Finding, ...]:
    """Every check of the four functions in the course's order, then the notes of those that pass.
    A call that raises or returns the wrong shapes is one failed ``call`` finding and ends the
    checks of that function only. A fault in slamviz's own checks of a function ends those alone;
    the others run, then ``CheckFault`` carries their findings. ``sigmas``: the model's noise the
    functions are probed with (the course's by default)."""
    course = Setting(sigmas)
    findings: list[Finding] = []
    faults = []
    for suite in SUITES:
        try:
            verdict = _findings(lambda suite=suite: suite.checks(student, course))
            findings += verdict
            if all(f.passed for f in verdict):
                findings += suite.notes(student, course)
        except (StudentFailure, SlamvizError):
            raise  # the student's file (a worker lost, a timeout outside a call) or bad input: as before
        except Exception as exc:  # noqa: BLE001 (a fault in slamviz's own check: that suite's alone)
            faults.append(f"{suite.FUNCTION}: {type(exc).__name__}: {exc}")
    renamed = [
        Finding(name, "name", True, f"your file calls it {own}, the course {name}: checked as {own}", note=True)
        for name, own in student.renamed.items()
    ]
    if faults:
        raise CheckFault((*renamed, *findings), faults)
    return (*renamed, *findings)


class CheckFault(SlamvizError):
    """slamviz's own checks of some functions raised (not the student's code): no verdict, the
    other functions' ``findings`` kept."""

    def __init__(self, findings: tuple[Finding, ...], faults: list[str]) -> None:
        super().__init__(f"slamviz could not finish its checks of {'; '.join(faults)} (a fault in slamviz, not in the file)")
        self.findings = findings


def _findings(checks: Callable[[], Iterable[Finding]]) -> list[Finding]:
    """The findings ``checks`` yields until a call fails, then that call's finding."""
    found: list[Finding] = []
    try:
        for finding in checks():  # one at a time: those before a failed call are kept
            found.append(finding)  # noqa: PERF402
    except CallFailed as stop:
        found.append(stop.finding)
    return found
