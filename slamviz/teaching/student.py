"""A student's own filter, in the course's shapes, loaded from a Python file and called safely.

The file defines the course's functions (CMU 16-833's EKF-SLAM homework):

    warp2pi(angle) -> angle in [-pi, pi]
    init_landmarks(init_measure (2k,1), init_measure_cov (2,2), init_pose (3,1), init_pose_cov (3,3))
        -> k, landmarks (2k,1), landmark_cov (2k,2k)
    predict(X (3+2k,1), P, control (2,1), control_cov (3,3), k) -> X_pre, P_pre
    update(X_pre, P_pre, measure (2k,1), measure_cov (2,2), k) -> X, P

A call that raises or returns the wrong shapes becomes a ``StudentFailure`` that carries the
student's own traceback, so slamviz reports it instead of crashing.
"""

from __future__ import annotations

import importlib.util
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Callable

import numpy as np

from slamviz.errors import SlamvizError

FUNCTIONS = ("warp2pi", "init_landmarks", "predict", "update")


class StudentFailure(Exception):
    """A student function raised, or returned something unusable; ``details`` is the traceback."""

    def __init__(self, function: str, message: str, details: str = "") -> None:
        self.function, self.message, self.details = function, message, details
        super().__init__(f"{function}: {message}")


@dataclass(frozen=True)
class StudentFilter:
    """The four functions of a student's file, each wrapped by ``call``."""

    path: str
    module: ModuleType

    def call(self, function: str, *args: Any, shapes: tuple[tuple[int, ...], ...] | None = None) -> Any:
        """``function(*args)`` on copies of the arguments; results are checked against ``shapes``
        (one per returned array) and returned as float arrays."""
        fn: Callable[..., Any] = getattr(self.module, function)
        copies = [np.array(a, dtype=np.float64) if isinstance(a, np.ndarray) else a for a in args]
        try:
            out = fn(*copies)
        except Exception as exc:  # the student's code: anything may go wrong
            raise StudentFailure(function, f"raised {type(exc).__name__}: {exc}", _student_traceback(exc, self.path)) from None
        if shapes is None:
            return out
        results = out if isinstance(out, tuple) else (out,)
        if len(results) != len(shapes):
            raise StudentFailure(function, f"returned {len(results)} values, expected {len(shapes)}")
        checked = []
        for i, (value, shape) in enumerate(zip(results, shapes)):
            try:
                array = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise StudentFailure(function, f"return value {i + 1} is not numeric: {type(value).__name__}") from None
            if array.shape != shape:
                raise StudentFailure(function, f"return value {i + 1} has shape {array.shape}, expected {shape}")
            if not np.all(np.isfinite(array)):
                raise StudentFailure(function, f"return value {i + 1} holds NaN or infinity")
            checked.append(array)
        return tuple(checked) if len(checked) > 1 else checked[0]


def load_student(path: str | Path) -> StudentFilter:
    """Import ``path`` as a module; a ``SlamvizError`` if it cannot be imported or lacks a function."""
    path = Path(path)
    if not path.is_file():
        raise SlamvizError(f"{path}: expected a Python file with the course's functions, found no such file")
    spec = importlib.util.spec_from_file_location(f"slamviz_student_{abs(hash(str(path.resolve())))}", path)
    if spec is None or spec.loader is None:
        raise SlamvizError(f"{path}: cannot be imported as Python")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        details = _student_traceback(exc, str(path))
        raise SlamvizError(f"{path}: importing it raised {type(exc).__name__}: {exc}\n{details}") from None
    missing = [name for name in FUNCTIONS if not callable(getattr(module, name, None))]
    if missing:
        raise SlamvizError(f"{path}: expected the course's functions, missing {', '.join(missing)}")
    return StudentFilter(str(path), module)


def _student_traceback(exc: BaseException, path: str) -> str:
    """The traceback frames from the student's file only (slamviz's own frames are noise to them)."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename).resolve() == Path(path).resolve()]
    lines = traceback.format_list(frames) + traceback.format_exception_only(type(exc), exc)
    return "".join(lines).rstrip()
