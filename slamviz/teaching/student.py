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
import time
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np

from slamviz.core import threads
from slamviz.errors import SlamvizError
from slamviz.teaching import channel, worker

FUNCTIONS = worker.FUNCTIONS
DEFAULT_TIMEOUT = 5.0  # seconds per call; importing may take IMPORT_CALLS times as long
IMPORT_CALLS = 4
START_KINDS, CALL_KINDS = ("loaded", "import failed"), ("returned", "raised")  # worker.py's replies
KEPT_VARIABLES = ("PATH", "HOME", "LANG", "LC_ALL", "LC_CTYPE", "TMPDIR", "TZ")
PR_SET_DUMPABLE = 4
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
        self, path: str | os.PathLike[str], timeout: float = DEFAULT_TIMEOUT, python: str | None = None,
        poll: Callable[[], None] | None = None,
    ) -> None:
        self.path, self.timeout = str(path), timeout
        self.poll = poll  # called while a reply is awaited; it may raise (Ctrl-C requested: play --watch)
        self.python = python or sys.executable  # the worker's interpreter: slamviz's, or a course's (numpy 1, say)
        self._captured = tempfile.TemporaryFile()
        self._process: subprocess.Popen[bytes] | None = None
        self._conn: socket.socket | None = None
        self._prepared = False  # the worker waits to be told to import the file (``prepare``)
        self.renamed: dict[str, str] = {}  # course name -> the file's spelling of it (worker.WARP2PI), once started

    def __enter__(self) -> StudentFilter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
        self._captured.close()

    def prepare(self) -> None:
        """Start the worker ahead of the import: Python and numpy loaded, the file not yet read, so
        that ``start`` only imports it (``play --watch`` prepares the next try's worker while it
        waits for a save)."""
        self.close()
        self._spawn("--when-told")
        self._prepared = True

    def start(self) -> None:
        """Start the worker (or tell the prepared one) and import the file; a ``StudentFailure``
        (function "import") if the import fails or a function is missing, a ``SlamvizError`` if a
        package is not installed."""
        if self._prepared and self._process is not None and self._process.poll() is None:
            try:
                channel.send(self._conn, ("import", None))
            except OSError:  # it ended meanwhile: its reply (or its end) says why
                pass
        else:
            self.close()
            self._spawn()
        self._prepared = False
        kind, payload = self._reply("import", IMPORT_CALLS * self.timeout, "importing the file", START_KINDS)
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
            named = [name + (f" (did you mean {' or '.join(near[name])}?)" if near.get(name) else "")
                     for name in missing]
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
        try:
            channel.send(self._conn, (function, args))
        except OSError:  # the worker closed its end: its reply (or its end) says why
            pass
        kind, payload = self._reply(function, self.timeout, "the call", CALL_KINDS)
        if kind == "raised":
            name, message, details, _, hint = payload
            raise StudentFailure(function, f"raised {name}: {message}", details, hint)
        return payload if shapes is None else _checked(function, payload, shapes)

    def output(self) -> str:
        """Everything the student's code printed so far (stdout and stderr, in order)."""
        size = os.fstat(self._captured.fileno()).st_size
        return os.pread(self._captured.fileno(), size, 0).decode("utf-8", "replace")

    def close(self) -> None:
        """End the worker and every process it started (its process group), busy or not."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._process is not None:
            _kill_group(self._process)  # its output is flushed after every call (PYTHONUNBUFFERED)

    def _spawn(self, *flags: str) -> None:
        """The worker process, connected, in a session of its own."""
        parent, child = socket.socketpair()
        _undumpable()
        try:
            self._process = subprocess.Popen(
                [self.python, worker.__file__, str(child.fileno()), self.path, *flags],
                pass_fds=(child.fileno(),),  # and no other descriptor of slamviz's (close_fds)
                stdin=subprocess.DEVNULL,
                stdout=self._captured,
                stderr=subprocess.STDOUT,
                env=_worker_environment(),
                start_new_session=True,  # Ctrl-C and terminal signals are slamviz's; its group is killed at the end
            )
        except OSError as exc:
            parent.close()
            raise SlamvizError(f"{self.python}: cannot run it as the student's Python ({exc.strerror})") from None
        finally:
            child.close()
        self._conn = parent

    def _reply(self, function: str, limit: float, what: str, kinds: tuple[str, ...]) -> tuple[str, Any]:
        """The worker's answer, one of ``kinds``, within ``limit`` seconds (a whole message: a
        partial one does not hold slamviz), else the worker is ended and the failure raised."""
        assert self._conn is not None and self._process is not None
        try:
            kind, payload = channel.receive(self._conn, time.monotonic() + limit, self.poll)
        except TimeoutError:
            _kill_group(self._process)
            raise self._failed(
                StudentFailure(function, f"{what} did not return within {limit:g} s (stopped)", timed_out=True),
            ) from None
        except (EOFError, ConnectionError):
            try:
                code = self._process.wait(timeout=0.5)  # it ended: os._exit or a crash
            except subprocess.TimeoutExpired:  # alive, with its channel closed: the student's code did that
                _kill_group(self._process)
                raise self._failed(StudentFailure(function, f"{what} closed the channel to slamviz (stopped)")) from None
            _kill_group(self._process)  # what it started, if anything
            ended = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            raise self._failed(
                StudentFailure(function, f"{what} ended the student's process ({ended}: os._exit or a crash)")
            ) from None
        except (channel.MalformedMessage, ValueError, TypeError) as exc:
            kind, payload = "malformed", str(exc)
        if kind not in kinds or not _well_formed(kind, payload):
            _kill_group(self._process)
            shown = payload if kind == "malformed" else f"a {kind!r} message of {type(payload).__name__}"
            raise self._failed(StudentFailure(function, f"{what} sent what is not a reply ({shown:.200})"))
        return kind, payload

    def _failed(self, failure: StudentFailure) -> StudentFailure:
        self.close()
        return failure


def _well_formed(kind: object, payload: object) -> bool:
    """Whether a worker's message is one ``worker.py`` sends (anything else is the student's doing)."""
    strings = lambda items: isinstance(items, (list, tuple)) and all(isinstance(i, str) for i in items)  # noqa: E731
    if kind in ("import failed", "raised"):
        return strings(payload) and len(payload) == 5
    if kind == "loaded":
        if not (isinstance(payload, (list, tuple)) and len(payload) == 3):
            return False
        missing, renamed, near = payload
        return (strings(missing) and isinstance(renamed, dict) and strings(list(renamed.values()))
                and isinstance(near, dict) and all(strings(v) for v in near.values()))
    return kind == "returned"  # its payload is judged by ``_checked``


def _worker_environment() -> dict[str, str]:
    """The worker's environment: what Python and locales need, nothing of the grader's secrets."""
    kept = {name: os.environ[name] for name in KEPT_VARIABLES if name in os.environ}
    # No bytecode written: not into the student's folder, nor (under a file-size limit, cut short)
    # into slamviz's own, where channel.py's cache would break every later run.
    quiet = {"PYTHONUNBUFFERED": "1", "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"}
    return {**kept, **threads.worker_environment(), **quiet}


def _kill_group(process: subprocess.Popen) -> None:
    """SIGKILL to the worker's process group (its children too, after the worker itself ended:
    Linux keeps a group's id from reuse while it has members), then reap the worker."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):  # the group is gone already
        pass
    process.wait()


def _undumpable() -> None:
    """Make this process non-dumpable (Linux prctl PR_SET_DUMPABLE 0): then another process of the
    same user cannot open /proc/<slamviz>/fd/... to write into slamviz's output, nor attach to it."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(PR_SET_DUMPABLE, 0, 0, 0, 0)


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
            what = f"{value.get('type')} ({value.get('error')})"
            raise StudentFailure(function, f"return value {i + 1} is not numeric: {what:.300}")
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise StudentFailure(function, f"return value {i + 1} is not numeric") from None
        if array.shape != shape:
            raise StudentFailure(function, f"return value {i + 1} has shape {array.shape}, expected {shape}")
        if not np.all(np.isfinite(array)):
            raise StudentFailure(function, f"return value {i + 1} holds NaN or infinity")
        checked.append(array)
    return tuple(checked) if len(checked) > 1 else checked[0]
