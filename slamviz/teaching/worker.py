"""The process a student's file runs in: ``python worker.py FD STUDENT.py``.

Run as a script (not as part of slamviz), so the student's code shares nothing with slamviz's
reference engine: not its modules (a monkeypatched numpy stays here), not its output streams
(the parent points this process's stdout and stderr at a capture file), not its exit (a
``sys.exit`` or a ``BaseException`` is a reply, an ``os._exit`` only ends this process).

Over the connection on file descriptor FD, messages are plain tuples, so nothing of the
student's needs unpickling in slamviz:

    -> ("loaded", missing functions) | ("import failed", Failure) after importing STUDENT.py
    <- (function name, arguments)
    -> ("returned", portable result) | ("raised", Failure)

A Failure is (exception type, message, the student's frames as text, missing module or "", hint).
"""

from __future__ import annotations

import importlib.util
import numbers
import os
import sys
import threading
import time
import traceback
from multiprocessing.connection import Connection
from pathlib import Path

FUNCTIONS = ("warp2pi", "init_landmarks", "predict", "update")
SCALAR_ERRORS = ("setting an array element with a sequence", "arrays can be converted to Python scalars")


def main() -> None:
    fd, path = int(sys.argv[1]), Path(sys.argv[2]).resolve()
    sys.path[0] = str(path.parent)  # the submission's folder, as if its file were run there
    sys.argv = [str(path)]
    conn = Connection(fd)
    _exit_with_parent()
    try:
        module = _import(path)
    except BaseException as exc:  # noqa: BLE001 - SystemExit and KeyboardInterrupt are the student's too
        conn.send(("import failed", _failure(exc, path)))
        return
    conn.send(("loaded", [name for name in FUNCTIONS if not callable(getattr(module, name, None))]))
    while True:
        try:
            function, args = conn.recv()
        except EOFError:  # slamviz closed the connection: we are done
            return
        try:
            reply = ("returned", _portable(getattr(module, function)(*args)))
        except BaseException as exc:  # noqa: BLE001
            reply = ("raised", _failure(exc, path))
        sys.stdout.flush()
        conn.send(reply)


def _import(path: Path) -> object:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path} cannot be imported as Python")
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # so the student's helpers can import it back
    spec.loader.exec_module(module)
    return module


def _portable(value: object) -> object:
    """The student's result as ints, float arrays and tuples of them (for anything else a dict
    naming its type), so that the parent can read it without the student's classes."""
    if isinstance(value, tuple):
        return tuple(_portable(v) for v in value)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    import numpy as np

    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        return {"type": type(value).__name__, "error": str(exc)}


def _failure(exc: BaseException, path: Path) -> tuple[str, str, str, str, str]:
    """What the parent reports: the exception, the student's own frames, a hint for the common
    numpy-2 scalar conversion errors."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename).resolve().parent == path.parent]
    details = "".join(traceback.format_list(frames) + traceback.format_exception_only(type(exc), exc)).rstrip()
    missing = (exc.name or "") if isinstance(exc, ModuleNotFoundError) else ""
    hint = ""
    if isinstance(exc, (TypeError, ValueError)) and any(text in str(exc) for text in SCALAR_ERRORS) and frames:
        where = frames[-1]
        hint = (
            f"numpy 2 converts only single elements to numbers: at {Path(where.filename).name}:{where.lineno} "
            f"({(where.line or '').strip()}) index an element, x[0, 0] or x.item(), not a row x[0]"
        )
    message = f"sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else str(exc)
    return type(exc).__name__, message, details, missing, hint


def _exit_with_parent() -> None:
    """End this process when slamviz's ends (even if a student function never returns)."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


if __name__ == "__main__":
    main()
