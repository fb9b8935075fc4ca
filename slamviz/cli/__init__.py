# PYTHON_ARGCOMPLETE_OK (argcomplete's marker: its global completion completes slamviz)
"""The ``slamviz`` command: one module per subcommand, user errors turned into exit codes here.

Only the chosen command's module is imported (``eval`` never loads Rerun); the others appear
in ``slamviz --help`` by their one-line help. Shell completion (argcomplete, when the shell's
hook sets _ARGCOMPLETE) builds the parser of the command on the line being completed, so it
completes the command names and that command's options; argcomplete is imported only then.
"""

from __future__ import annotations

import argparse
import errno
import gc
import importlib
import io
import logging
import os
import signal
import stat
import sys
import time
from typing import NoReturn

from slamviz import __version__
from slamviz.errors import SlamvizError
from slamviz.sinks.stopping import Stopped, take_over

LOG = logging.getLogger("slamviz")  # -q and -v set its level (see sinks.console)

#: Rerun's log filter unless RUST_LOG is set: its own warnings, but not the ANSI-coloured lines
#: of its file writer, which fails on a full disk, nor of the stream's flush and buffer after
#: that failure: slamviz reports those itself, on one line. Read when rerun is imported.
RERUN_LOG = (
    "warn,re_log_encoding::rrd::file_sink=off,re_log_encoding::rrd::encoder=off,"
    "re_sdk::recording_stream=off,re_sdk::log_sink=off"
)
#: errors of a write that found no room: the command says so on one line, exit 2
NO_ROOM = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
#: errors of a path the user may not read or enter (chmod 000): one line naming it, exit 2
NOT_ALLOWED = (errno.EACCES, errno.EPERM)

#: command -> (its module in slamviz.cli, its one-line help)
COMMANDS = {
    "play": ("play", "record every predict and update step for the Rerun viewer"),
    "eval": ("eval", "run the filter and print the final landmarks (with errors when truth is given)"),
    "check": ("check", "check a student's EKF-SLAM functions (warp2pi, init_landmarks, predict, update)"),
    "sweep": ("sweep", "a parameter study: runs with one filter setting changed at a time, side by side"),
    "simulate": ("simulate", "generate a data file with known ground truth"),
    "consistency": ("consistency", "Monte Carlo NEES / NIS of the filter on a simulated world, against their bands"),
    "compare": ("compare", "the EKF against the batch optimum of the same problem (needs gtsam: the datasets extra)"),
    "snapshot": ("snapshot", "render a recording's stored layout, or any of its views, to PNGs"),
    "figures": ("figures", "a write-up's figures from a recording, each a titled PNG, in one go"),
    "fetch-path": ("fetch_path", "print where a named dataset's file is (course, victoria-park, plaza1, ...)"),
    "export-tum": ("export_tum", "write the estimated, true and dead-reckoned trajectories as TUM files for evo"),
    "export-g2o": ("export_g2o", "write a data file as a g2o graph (EDGE_SE2, EDGE_SE2_XY), readable by gtsam's readG2o"),
}


class Parser(argparse.ArgumentParser):
    """argparse's parser (also each command's: subparsers take their parent's class), its usage
    errors one line like every other error instead of the usage block and the message."""

    commands: dict[str, argparse.ArgumentParser] = {}  # the top parser's: each command's own parser

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")

    def parse_args(self, args=None, namespace=None) -> argparse.Namespace:
        """argparse's, but an option no parser knows is the command's error (``slamviz play: ...``,
        pointing at ``slamviz play --help``), not the top parser's."""
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            self.commands.get(getattr(parsed, "command", None), self).error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the full options of the command ``argv`` names and a help line for the rest."""
    parser = Parser(
        prog="slamviz",
        description="See how 2D landmark EKF-SLAM thinks: run the filter on a data file of "
        "controls and range-bearing measurements, evaluate it, record every step for Rerun.",
    )
    parser.add_argument("-V", "--version", action="version", version=f"slamviz {__version__}")
    add_verbosity_options(parser, logging.WARNING)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = next((a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")), None)
    for name, (module, help) in COMMANDS.items():
        if name == chosen:
            importlib.import_module(f"slamviz.cli.{module}").add_parser(sub, help)
            add_verbosity_options(sub.choices[name], argparse.SUPPRESS)  # after the command too: the last one said wins
        else:
            sub.add_parser(name, help=help)
    parser.commands = sub.choices
    return parser


def add_verbosity_options(parser: argparse.ArgumentParser, default: object) -> None:
    """-q and -v, as the level of the ``slamviz`` logger (``sinks.console``); a command's own
    default is SUPPRESS, so that it keeps what was given before the command."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=logging.ERROR, default=default,
                       help="results and errors only: no progress bar, no status line (what was written, processed)")
    group.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=logging.INFO, default=default,
                       help="also say where the runs execute (executor, workers) and how long each phase took")


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv``, run the command; user errors print one line and give a non-zero exit code."""
    began = time.perf_counter()
    os.environ.setdefault("RUST_LOG", RERUN_LOG)
    if argv is None and "_ARGCOMPLETE" in os.environ:  # the shell asks for completions, and nothing else runs
        _complete()
    if sys.stdout is None or sys.stderr is None:  # started with >&- (or 2>&-): nothing could say what happened
        if sys.stderr is not None:
            print("slamviz: cannot write the output: standard output is closed", file=sys.stderr)
        return 2
    _whole_writes_to_a_file()
    previous = take_over((signal.SIGTERM, signal.SIGHUP), _stopped)  # a run's StopRequests take over while in place
    try:
        args = build_parser(argv).parse_args(argv)  # inside: Ctrl-C while the commands import is one line too
        if argv is None:  # the command is the process (its console script, python -m slamviz)
            _pyarrow_without_pandas()
        _say_at(args.verbosity)
        started = time.perf_counter()
        code = args.handler(args)
        LOG.info("%s: %.2f s, after %.2f s importing it and parsing its options", args.command,
                 time.perf_counter() - started, started - began)
        sys.stdout.flush()  # a full disk behind stdout shows here, not at exit
        return code
    except SlamvizError as exc:
        print(f"slamviz: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("slamviz: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (e.g. | head): not an error of ours
        _drop_stdout()
        return 141
    except OSError as exc:
        if exc.errno in NOT_ALLOWED and exc.filename:  # a file, or a folder on its way, the user may not enter
            print(f"slamviz: {exc.filename}: {exc.strerror}", file=sys.stderr)
            return 2
        if exc.errno not in NO_ROOM:
            raise
        _drop_stdout()
        where = f"{exc.filename}: cannot write there" if exc.filename else "cannot write the output"
        print(f"slamviz: {where}: {exc.strerror}", file=sys.stderr)
        return 2
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if argv is None:  # the process ends next: its interpreter's teardown need not walk every object
            gc.freeze()  # again for cycles (0.15-0.2 s of a 1 s play); atexit and refcounts still run


class _ToStderr(logging.Handler):
    """What slamviz logs, as ``slamviz: MESSAGE`` lines on the standard error of the moment."""

    def emit(self, record: logging.LogRecord) -> None:
        print(f"slamviz: {record.getMessage()}", file=sys.stderr, flush=True)


def _say_at(level: int) -> None:
    """Set the ``slamviz`` logger to ``level`` (-q ERROR, WARNING, -v INFO), its lines on stderr."""
    LOG.setLevel(level)
    LOG.propagate = False
    if not any(isinstance(h, _ToStderr) for h in LOG.handlers):
        LOG.addHandler(_ToStderr())


def _pyarrow_without_pandas() -> None:
    """pyarrow's first conversion of a Python list imports pandas, when it is installed, to ask
    whether the list is a pandas object: 0.24 s, most of what ``play`` took beyond Rerun's own
    import. slamviz never hands it one, so when the command is the process and its modules have
    imported pyarrow (Rerun), that first question is asked here with pandas hidden: pyarrow then
    takes pandas as absent for such checks (a pandas object given to ``pa.array`` would read as a
    plain sequence) until something asks it for pandas by name (``from_pandas``, ``to_pandas``).
    A program that calls ``main(argv)`` keeps pyarrow as it was."""
    if "pyarrow" not in sys.modules or "pandas" in sys.modules:
        return
    sys.meta_path.insert(0, _NO_PANDAS)
    try:
        sys.modules["pyarrow"].array([0])
    finally:
        sys.meta_path.remove(_NO_PANDAS)


class _NoPandas:
    """A finder (``sys.meta_path``) that says pandas is not installed."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        if name == "pandas":
            raise ModuleNotFoundError("No module named 'pandas'", name=name)


_NO_PANDAS = _NoPandas()


def _complete() -> NoReturn:
    """Print the completions of the line the shell's hook gives (COMP_LINE up to COMP_POINT) and
    exit (``argcomplete.autocomplete`` does). Exit 1, printing nothing, without argcomplete or
    where the hook's variables are not argcomplete's (a Tab never shows a traceback)."""
    try:
        import argcomplete

        line, point, skip = os.environ["COMP_LINE"], int(os.environ["COMP_POINT"]), int(os.environ["_ARGCOMPLETE"])
        argcomplete.autocomplete(build_parser(line[: max(point, 0)].split()[skip:]))
    except (ImportError, KeyError, ValueError):
        pass
    os._exit(1)  # autocomplete exits itself once it has answered


def _stopped(signum: int, frame: object) -> NoReturn:
    """SIGTERM or SIGHUP where no run handles it (the imports at start-up, ``eval``): ``Stopped``,
    as Ctrl-C is KeyboardInterrupt, so it ends in one line, exit 128 + the signal's number, and the
    outputs' temporary files go."""
    raise Stopped(signum)


class _WholeWrites(io.RawIOBase):
    """A file descriptor whose every write is whole or an ``OSError``: a short write (a file-size
    limit reached) is retried, and the retry says why. Python's own stdout let it pass silently."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self.fd

    def write(self, data) -> int:
        view, done = memoryview(data).cast("B"), 0
        while done < len(view):
            done += os.write(self.fd, view[done:])
        return done


def _whole_writes_to_a_file() -> None:
    """When stdout is a regular file, route it through ``_WholeWrites`` (a full file is then an
    error the caller reports, not output cut short with exit 0)."""
    try:
        regular = stat.S_ISREG(os.fstat(sys.stdout.fileno()).st_mode)
    except (OSError, ValueError, AttributeError):  # not a real descriptor (a test's capture)
        return
    if regular:
        sys.stdout.flush()
        whole = io.BufferedWriter(_WholeWrites(sys.stdout.fileno()))
        sys.stdout = io.TextIOWrapper(whole, encoding=sys.stdout.encoding, errors=sys.stdout.errors)


def _drop_stdout() -> None:
    """Point stdout at the null device, so the exit's flush of what could not be written is quiet."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
