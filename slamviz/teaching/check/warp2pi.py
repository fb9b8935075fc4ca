"""warp2pi: angles wrapped into [-pi, pi], one at a time (the course) and in arrays (a note)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from slamviz.core.numerics import Vector, wrap
from slamviz.teaching.check.findings import Finding, call, finding
from slamviz.teaching.check.probes import Setting, column
from slamviz.teaching.student import StudentFailure, StudentFilter

ANGLES = (
    ("3*pi/2", 1.5 * np.pi),
    ("-3*pi/2", -1.5 * np.pi),
    ("7", 7.0),
    ("-7", -7.0),
    ("pi/4", np.pi / 4),
    ("pi", np.pi),
    ("-0.5", -0.5),
)
FAR_ANGLES = (("10", 10.0), ("-20", -20.0), ("100", 100.0))
WRAP_HINT = "(angle + np.pi) % (2 * np.pi) - np.pi wraps floats and numpy arrays alike"

FUNCTION = "warp2pi"
#: The checks in the course's setting, in order (a grade's tests).
CHECKS = ("float angles",)


def _wrap_problems(labels: list[str], values: Vector, outputs: Vector) -> list[str]:
    """Outputs outside [-pi, pi] or not the same angle as the input (pi and -pi both accepted)."""
    return [
        f"warp2pi({label}) is {out:+.4f}, expected {float(wrap(a)):+.4f}"
        for label, a, out in zip(labels, values, outputs)
        if not (-np.pi - 1e-9 <= out <= np.pi + 1e-9 and abs(wrap(out - a)) < 1e-9)
    ]


def checks(student: StudentFilter, setting: Setting) -> Iterator[Finding]:
    """One angle at a time, as the course calls it."""
    labels, values = [label for label, _ in ANGLES], np.array([a for _, a in ANGLES])
    outputs = [float(call(student, "warp2pi", f"warp2pi({label})", float(a), shapes=((),))) for label, a in ANGLES]
    yield finding(
        "warp2pi",
        "float angles",
        _wrap_problems(labels, values, outputs),
        f"floats wrap into [-pi, pi] ({', '.join(labels)})",
        WRAP_HINT,
    )


def notes(student: StudentFilter, course: Setting) -> list[Finding]:
    """Angles beyond 3 pi and a column of angles, which the course never passes: failures are notes
    (its own rule: warp2pi has no setting to vary)."""
    return list(_far_angle_notes(student))


def _far_angle_notes(student: StudentFilter) -> Iterator[Finding]:
    try:
        outputs = [float(student.call("warp2pi", a, shapes=((),))) for _, a in FAR_ANGLES]
    except StudentFailure as failure:
        problems = [failure.message]
    else:
        problems = _wrap_problems([label for label, _ in FAR_ANGLES], np.array([a for _, a in FAR_ANGLES]), outputs)
    if problems:
        yield Finding(
            "warp2pi",
            "far angles",
            True,
            f"warp2pi wraps only angles near [-pi, pi] ({'; '.join(problems)}); exact for the course's angles, "
            "which stay within 3 pi",
            WRAP_HINT,
            note=True,
        )
    labels, values = [label for label, _ in ANGLES], column([a for _, a in ANGLES])
    try:
        out = student.call("warp2pi", values, shapes=(values.shape,))
    except StudentFailure as failure:
        problem = failure.message
    else:
        problem = "; ".join(_wrap_problems(labels, values[:, 0], out[:, 0]))
    if problem:
        yield Finding(
            "warp2pi",
            "array of angles",
            True,
            f"warp2pi accepts one angle at a time only (a {values.shape} column of angles: {problem}); "
            "exact for the course, which wraps one angle at a time",
            WRAP_HINT,
            note=True,
        )
