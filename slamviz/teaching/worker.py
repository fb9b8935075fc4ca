"""The process a student's file runs in: ``python worker.py FD STUDENT.py``.

Run as a script (not as part of slamviz), so the student's code shares nothing with slamviz's
reference engine: not its modules (a monkeypatched numpy stays here), not its output streams
(the parent points this process's stdout and stderr at a capture file), not its exit (a
``sys.exit`` or a ``BaseException`` is a reply, an ``os._exit`` only ends this process).

It needs nothing but the standard library and numpy, so it may run under another interpreter
(``check --python``: a course's own venv, numpy 1 say). Over the connection on file descriptor FD,
messages are plain tuples, so nothing of the student's needs unpickling in slamviz, and arrays
cross as ``{"shape": ..., "float64": bytes}`` (``plain``), which every numpy version reads:

    -> ("loaded", (missing, renamed, near)) | ("import failed", Failure) after importing STUDENT.py
    <- (function name, arguments)
    -> ("returned", portable result) | ("raised", Failure)

A Failure is (exception type, message, the student's frames as text, missing module or "", hint).
``missing`` lists the course functions the file does not define, ``renamed`` maps a course name to
the student's spelling of it where that is one of its usual variants (``wrap2pi``, ``wrapToPi``,
``wrap_to_pi``: called under it), ``near`` maps each missing name to the file's functions whose
names are close to it.
"""

from __future__ import annotations

import difflib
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
#: Spellings of warp2pi students use, as ``_spelling`` reduces them.
WARP2PI = {"warp2pi", "warpangle", "anglewarp"}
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
    missing, renamed, near = _names(module)
    conn.send(("loaded", (missing, renamed, near)))
    while True:
        try:
            function, args = conn.recv()
        except EOFError:  # slamviz closed the connection: we are done
            return
        try:
            out = getattr(module, renamed.get(function, function))(*arrays(args))
            reply = ("returned", plain(_portable(out)))
        except BaseException as exc:  # noqa: BLE001
            reply = ("raised", _failure(exc, path))
        sys.stdout.flush()
        conn.send(reply)


def _names(module: object) -> tuple[list[str], dict[str, str], dict[str, list[str]]]:
    """(missing, renamed, near) of the module's functions against the course's (see above)."""
    own = [name for name, value in vars(module).items() if callable(value) and not name.startswith("__")]
    renamed = {}
    if not callable(getattr(module, "warp2pi", None)):
        renamed.update({"warp2pi": name for name in own if _spelling(name) in WARP2PI})
    missing = [name for name in FUNCTIONS if name not in renamed and not callable(getattr(module, name, None))]
    near = {name: difflib.get_close_matches(name, own, n=3, cutoff=0.6) for name in missing}
    return missing, renamed, near


def _spelling(name: str) -> str:
    """A function name reduced to compare spellings: lower case, no underscores, "to" as 2, wrap as warp."""
    return name.lower().replace("_", "").replace("to", "2").replace("wrap", "warp")


def _import(path: Path) -> object:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path} cannot be imported as Python")
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # so the student's helpers can import it back
    spec.loader.exec_module(module)
    return module


def plain(value: object) -> object:
    """``value`` with every numpy array (in tuples, at any depth) as {"shape", "float64": bytes} and
    every numpy scalar as a Python number: what unpickles under any numpy, or none."""
    if isinstance(value, tuple):
        return tuple(plain(v) for v in value)
    if type(value).__module__ == "numpy":
        if type(value).__name__ == "ndarray":
            return {"shape": tuple(value.shape), "float64": value.astype("float64").tobytes()}
        return value.item()
    return value


def arrays(value: object) -> object:
    """``plain``'s inverse: each {"shape", "float64"} a numpy array again (floats; tuples kept)."""
    if isinstance(value, tuple):
        return tuple(arrays(v) for v in value)
    if isinstance(value, dict) and "float64" in value:
        import numpy as np

        return np.frombuffer(value["float64"], dtype=np.float64).reshape(value["shape"]).copy()
    return value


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
