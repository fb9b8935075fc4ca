"""warp2pi: floats and arrays of angles wrapped into [-pi, pi]."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from slamviz.core.numerics import Vector, wrap
from slamviz.teaching.check.findings import Finding, call, finding
from slamviz.teaching.check.probes import Setting, column
from slamviz.teaching.student import StudentFilter

ANGLES = (
    ("3*pi/2", 1.5 * np.pi),
    ("-3*pi/2", -1.5 * np.pi),
    ("7", 7.0),
    ("-7", -7.0),
    ("pi/4", np.pi / 4),
    ("pi", np.pi),
    ("-0.5", -0.5),
)
WRAP_HINT = "(angle + np.pi) % (2 * np.pi) - np.pi wraps floats and numpy arrays alike"


def _wrap_problems(labels: list[str], values: Vector, outputs: Vector) -> list[str]:
    """Outputs outside [-pi, pi] or not the same angle as the input (pi and -pi both accepted)."""
    return [
        f"warp2pi({label}) is {out:+.4f}, expected {float(wrap(a)):+.4f}"
        for label, a, out in zip(labels, values, outputs)
        if not (-np.pi - 1e-9 <= out <= np.pi + 1e-9 and abs(wrap(out - a)) < 1e-9)
    ]


def checks(student: StudentFilter, setting: Setting) -> Iterator[Finding]:
    labels, values = [label for label, _ in ANGLES], np.array([a for _, a in ANGLES])
    outputs = [
        float(call(student, "warp2pi", f"warp2pi({label})", float(a), shapes=((),))) for label, a in ANGLES
    ]
    yield finding(
        "warp2pi",
        "float angles",
        _wrap_problems(labels, values, outputs),
        f"floats wrap into [-pi, pi] ({', '.join(labels)})",
        WRAP_HINT,
    )
    angles = column(values)
    out = call(student, "warp2pi", f"a {angles.shape} column of angles", angles, shapes=(angles.shape,))
    yield finding(
        "warp2pi",
        "array of angles",
        _wrap_problems(labels, values, out[:, 0]),
        f"a {angles.shape} column of angles wraps element by element",
        WRAP_HINT,
    )
