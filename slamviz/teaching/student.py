"""A student's own filter, in the course's shapes, loaded from a Python file and called in its own process.

The file defines the course's functions (CMU 16-833's EKF-SLAM homework):

    warp2pi(angle) -> angle in [-pi, pi]
    init_landmarks(init_measure (2k,1), init_measure_cov (2,2), init_pose (3,1), init_pose_cov (3,3))
        -> k, landmarks (2k,1), landmark_cov (2k,2k)
    predict(X (3+2k,1), P, control (2,1), control_cov (3,3), k) -> X_pre, P_pre
    update(X_pre, P_pre, measure (2k,1), measure_cov (2,2), k) -> X, P

The file runs in a worker process (worker.py) with its folder importable. Whatever its code
does there (raise, exit, never return, print, monkeypatch numpy) becomes a ``StudentFailure``
or captured output, never a change in slamviz: each call has a time limit, after which the
worker is killed (and started afresh for the next call).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from slamviz.core import threads
from slamviz.errors import SlamvizError
from slamviz.teaching import worker

FUNCTIONS = worker.FUNCTIONS
DEFAULT_TIMEOUT = 5.0  # seconds per call; importing may take IMPORT_CALLS times as long
IMPORT_CALLS = 4
PACKAGES = {"cv2": "opencv-python", "sklearn": "scikit-learn", "yaml": "pyyaml", "PIL": "pillow"}


class StudentFailure(Exception):
    """A student function raised, exited, timed out or returned something unusable; ``details`` is
    the student's traceback, ``hint`` a known fix."""

    def __init__(self, function: str, message: str, details: str = "", hint: str = "", timed_out: bool = False) -> None:
        self.function, self.message, self.details, self.hint = function, message, details, hint
        self.timed_out = timed_out
        super().__init__(f"{function}: {message}")


class StudentFilter:
    """The functions of a student's file, each called through ``call`` in the worker process.

    Use it as a context manager, so that the worker and its capture file end with the caller's
    work (``close`` ends the worker alone; the next ``call`` starts it again).
    """

    def __init__(
        self, path: str | os.PathLike[str], timeout: float = DEFAULT_TIMEOUT, python: str | None = None
    ) -> None:
        self.path, self.timeout = str(path), timeout
        self.python = python or sys.executable  # the worker's interpreter: slamviz's, or a course's (numpy 1, say)
        self._captured = tempfile.TemporaryFile()
        self._process: subprocess.Popen[bytes] | None = None
        self._conn: Connection | None = None
        self.renamed: dict[str, str] = {}  # course name -> the file's spelling of it (worker.WARP2PI), once started

    def __enter__(self) -> StudentFilter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
        self._captured.close()

    def start(self) -> None:
        """Start the worker and import the file; a ``StudentFailure`` (function "import") if the
        import fails or a function is missing, a ``SlamvizError`` if a package is not installed."""
        parent, child = socket.socketpair()
        try:
            self._process = subprocess.Popen(
                [self.python, worker.__file__, str(child.fileno()), self.path],
                pass_fds=(child.fileno(),),
                stdin=subprocess.DEVNULL,
                stdout=self._captured,
                stderr=subprocess.STDOUT,
                env={**os.environ, **threads.worker_environment(), "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"},
                start_new_session=True,  # Ctrl-C and terminal signals are slamviz's, not the student's
            )
        except OSError as exc:
            parent.close()
            raise SlamvizError(f"{self.python}: cannot run it as the student's Python ({exc.strerror})") from None
        finally:
            child.close()
        self._conn = Connection(parent.detach())
        kind, payload = self._reply("import", IMPORT_CALLS * self.timeout, "importing the file")
        if kind == "import failed":
            name, message, details, missing, hint = payload
            if missing:
                self.close()
                package = PACKAGES.get(missing.split(".")[0], missing.split(".")[0])
                where = "here" if self.python == sys.executable else f"in {self.python}"
                raise SlamvizError(
                    f"{self.path} imports {missing}, which is not installed {where} nor a file beside it: "
                    f"pip install {package}"
                )
            raise self._failed(StudentFailure("import", f"importing it raised {name}: {message}", details, hint))
        missing, self.renamed, near = payload
        if missing:
            named = [name + (f" (did you mean {' or '.join(near[name])}?)" if near[name] else "") for name in missing]
            raise self._failed(
                StudentFailure(
                    "import", f"it defines no {', '.join(named)}: the course's functions are {', '.join(FUNCTIONS)}"
                ),
            )

    def call(self, function: str, *args: Any, shapes: tuple[tuple[int, ...], ...] | None = None) -> Any:
        """``function(*args)`` in the worker; results are checked against ``shapes`` (one per
        returned array) and returned as float arrays (an integer stays an int)."""
        if self._process is None or self._process.poll() is not None:
            self.start()
        assert self._conn is not None
        self._conn.send((function, worker.plain(args)))
        kind, payload = self._reply(function, self.timeout, "the call")
        if kind == "raised":
            name, message, details, _, hint = payload
            raise StudentFailure(function, f"raised {name}: {message}", details, hint)
        out = worker.arrays(payload)
        return out if shapes is None else _checked(function, out, shapes)

    def output(self) -> str:
        """Everything the student's code printed so far (stdout and stderr, in order)."""
        size = os.fstat(self._captured.fileno()).st_size
        return os.pread(self._captured.fileno(), size, 0).decode("utf-8", "replace")

    def close(self) -> None:
        """End the worker (killing it if it is still busy)."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._process is not None:
            try:
                self._process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()

    def _reply(self, function: str, limit: float, what: str) -> tuple[str, Any]:
        """The worker's answer within ``limit`` seconds, else the worker is ended and the failure raised."""
        assert self._conn is not None and self._process is not None
        if not self._conn.poll(limit):
            self._process.kill()
            raise self._failed(
                StudentFailure(function, f"{what} did not return within {limit:g} s (stopped)", timed_out=True),
            )
        try:
            return self._conn.recv()
        except EOFError:
            code = self._process.wait()
            ended = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            raise self._failed(
                StudentFailure(function, f"{what} ended the student's process ({ended}: os._exit or a crash)")
            ) from None

    def _failed(self, failure: StudentFailure) -> StudentFailure:
        self.close()
        return failure


def explanation(hint: str, details: str) -> str:
    """A failure's hint and the student's traceback, each on a line of its own below the message."""
    return "".join(f"\n{text}" for text in (f"hint: {hint}" if hint else "", details) if text)


def load_student_path(path: str | os.PathLike[str]) -> Path:
    """``path``, if it is a Python file; a ``SlamvizError`` if not."""
    path = Path(path)
    if not path.is_file():
        raise SlamvizError(f"{path}: expected a Python file with the course's functions, found no such file")
    if path.suffix != ".py":
        raise SlamvizError(f"{path}: expected a Python file (.py) with the course's functions")
    return path


def load_student(
    path: str | os.PathLike[str], timeout: float = DEFAULT_TIMEOUT, python: str | None = None
) -> StudentFilter:
    """A started ``StudentFilter`` of ``path`` (see ``load_student_path`` and ``StudentFilter.start``)."""
    student = StudentFilter(load_student_path(path), timeout, python)
    try:
        student.start()
    except BaseException:
        student.close()
        raise
    return student


def _checked(function: str, out: Any, shapes: tuple[tuple[int, ...], ...]) -> Any:
    """The returned arrays, each of its shape and finite; a ``StudentFailure`` naming the first that is not."""
    results = out if isinstance(out, tuple) else (out,)
    if len(results) != len(shapes):
        raise StudentFailure(function, f"returned {len(results)} values, expected {len(shapes)}")
    checked = []
    for i, (value, shape) in enumerate(zip(results, shapes)):
        if isinstance(value, dict):
            raise StudentFailure(function, f"return value {i + 1} is not numeric: {value['type']} ({value['error']})")
        array = np.asarray(value, dtype=np.float64)
        if array.shape != shape:
            raise StudentFailure(function, f"return value {i + 1} has shape {array.shape}, expected {shape}")
        if not np.all(np.isfinite(array)):
            raise StudentFailure(function, f"return value {i + 1} holds NaN or infinity")
        checked.append(array)
    return tuple(checked) if len(checked) > 1 else checked[0]
