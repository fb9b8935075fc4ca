"""The process a student's file runs in: ``python worker.py FD STUDENT.py [--when-told]``.

Run as a script (not as part of slamviz), so the student's code shares nothing with slamviz's
reference engine: not its modules (a monkeypatched numpy stays here), not its output streams
(the parent points this process's stdout and stderr at a capture file), not its exit (a
``sys.exit`` or a ``BaseException`` is a reply, an ``os._exit`` only ends this process).

Before the student's file is imported the process contains itself (``contain``): resource limits
(``LIMITS``: memory, CPU seconds, file size, processes), and, when it runs as root and the file
is readable by every user, the identity of ``nobody``. The parent starts it in a session of its
own with a clean environment and no file descriptor but its channel and the capture file, and
kills its whole process group when done. This keeps a careless or curious student from harming
the grader; a hostile class still needs a container (Gradescope's sandbox) around it.

It needs nothing but the standard library and numpy, so it may run under another interpreter
(``check --python``: a course's own venv, numpy 1 say). Messages on the socket FD are JSON
frames (``channel.py``, loaded by its path): nothing of the student's is ever unpickled in
slamviz, and arrays cross as shape and float64 bytes, which every numpy version reads:

    <- ("import", None) with --when-told: Python and numpy are loaded ahead, the file imported once told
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
import socket
import stat
import sys
import threading
import time
import traceback
from pathlib import Path


def _load_channel():
    """``channel.py`` beside this file, under a name no student module can shadow."""
    spec = importlib.util.spec_from_file_location("_slamviz_channel", Path(__file__).with_name("channel.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


channel = _load_channel()

#: Resource limits of the student's process (soft = hard; never above what the parent has).
LIMITS = {"RLIMIT_AS": 4 * 2**30, "RLIMIT_CPU": 600, "RLIMIT_FSIZE": 64 * 2**20, "RLIMIT_NPROC": 256,
          "RLIMIT_CORE": 0}
FUNCTIONS = ("warp2pi", "init_landmarks", "predict", "update")
#: Spellings of warp2pi students use, as ``_spelling`` reduces them.
WARP2PI = {"warp2pi", "warpangle", "anglewarp"}
SCALAR_ERRORS = ("setting an array element with a sequence", "arrays can be converted to Python scalars")


def main() -> None:
    fd, path = int(sys.argv[1]), Path(sys.argv[2]).resolve()
    sys.path[0] = str(path.parent)  # the submission's folder, as if its file were run there
    flags = sys.argv[3:]
    sys.argv = [str(path)]
    sock = socket.socket(fileno=fd)
    _exit_with_parent()
    contain(path)
    if "--when-told" in flags and not _told(sock):
        return
    try:
        module = _import(path)
    except BaseException as exc:  # noqa: BLE001 - SystemExit and KeyboardInterrupt are the student's too
        channel.send(sock, ("import failed", _failure(exc, path)))
        return
    missing, renamed, near = _names(module)
    channel.send(sock, ("loaded", (missing, renamed, near)))
    while True:
        try:
            function, args = channel.receive(sock)
        except EOFError:  # slamviz closed the connection: we are done
            return
        try:
            reply = ("returned", _portable(getattr(module, renamed.get(function, function))(*args)))
        except BaseException as exc:  # noqa: BLE001
            reply = ("raised", _failure(exc, path))
        sys.stdout.flush()
        channel.send(sock, reply)


def _told(sock: socket.socket) -> bool:
    """Wait to be told to import the file (numpy is loaded: ``contain``); False if slamviz closed
    the connection, or sent anything else."""
    try:
        return list(channel.receive(sock)) == ["import", None]
    except (EOFError, TypeError, ValueError, channel.MalformedMessage):
        return False


def contain(path: Path) -> None:
    """``LIMITS`` on this process, then, as root, the identity of ``nobody`` if it can read ``path``,
    its folder and the interpreter's packages (else root stays: the student could not be imported)."""
    import resource

    for name, value in LIMITS.items():
        limit = getattr(resource, name, None)
        if limit is not None:
            _, hard = resource.getrlimit(limit)
            value = value if hard == resource.RLIM_INFINITY else min(value, hard)
            resource.setrlimit(limit, (value, value))
    import numpy  # noqa: F401  (before the identity changes: the worker needs it whatever the student imports)

    readable = [path, path.parent, *(Path(entry) for entry in sys.path[1:] if os.path.isdir(entry))]
    if os.geteuid() == 0 and all(map(_readable_by_all, readable)):
        import pwd

        nobody = pwd.getpwnam("nobody")
        os.setgroups([])
        os.setgid(nobody.pw_gid)
        os.setuid(nobody.pw_uid)


def _readable_by_all(path: Path) -> bool:
    """Whether every user may read ``path`` (list it, if a folder) and pass the folders down to it."""
    folders_open = all(os.stat(p).st_mode & stat.S_IXOTH for p in path.parents)
    mode = os.stat(path).st_mode
    return folders_open and bool(mode & stat.S_IROTH) and (not stat.S_ISDIR(mode) or bool(mode & stat.S_IXOTH))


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


def _portable(value: object) -> object:
    """The student's result as ints, float arrays and tuples of them (for anything else a dict
    naming its type), so that the parent can read it without the student's classes."""
    if isinstance(value, tuple):
        return tuple(_portable(v) for v in value)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        if abs(int(value)) >= 2**63:  # raised here: the student's failure, reported as theirs
            digits = str(abs(int(value)))
            raise OverflowError(f"returned an integer of {len(digits)} digits ({digits[:12]}...): beyond 64 bits")
        return int(value)
    import numpy as np

    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        return {"type": type(value).__name__, "error": str(exc)}


def _failure(exc: BaseException, path: Path) -> tuple[str, str, str, str, str]:
    """What the parent reports: the exception, the student's own frames, a hint for the common
    numpy-2 scalar conversion errors."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__)  # "<frozen ...>" is no file, whatever the folder
              if not f.filename.startswith("<") and Path(f.filename).resolve().parent == path.parent]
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
