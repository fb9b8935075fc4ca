"""Where a recording goes: a file written atomically and verified, a viewer, a stream, or served
(``serve.py``)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import urllib.parse
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
import rerun_cli

from slamviz.core.net import refusal
from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_path, cannot_write, unwritable
from slamviz.sinks.rerun.columns import FILE_STREAMS
from slamviz.sinks.rerun.pump import Pump, pumped
from slamviz.sinks.rerun.serve import LOCAL, serving, until_stopped
from slamviz.sinks.stopping import StopRequests, check_requests

APPLICATION_ID = "slamviz"
POLL_S = 0.05  # how often the verifying child is looked at
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"  # where Rerun's --connect goes without --url
CONNECT_S = 3.0  # seconds a viewer has to accept the connection


def new_stream(recording_id: str | None = None) -> rr.RecordingStream:
    """A recording stream of application ``slamviz`` that logs on our timelines only."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    rec.set_log_time_enabled(False)
    return rec


@contextlib.contextmanager
def recording_file(path: str | os.PathLike[str], blueprint: rrb.Blueprint) -> Iterator[rr.RecordingStream]:
    """Record into a temporary file beside ``path``; put it in place only when the block finished,
    every byte and the footer are written and ``rerun rrd verify`` passes. Otherwise an existing
    file at ``path`` is left untouched; a write that fails (a full disk, a file-size limit) is a
    ``SlamvizError`` at the next step."""
    with atomic_path(path) as tmp:
        rec = new_stream()
        FILE_STREAMS.add(rec)  # its small entities sent in longer columns: nobody watches a file being written
        output = os.open(tmp, os.O_WRONLY | os.O_TRUNC)
        try:
            with pumped(rec, output, lambda pump: cannot_write(path, pump.error)):
                rec.send_blueprint(blueprint)
                yield rec
        finally:
            os.close(output)
        verify(tmp, shown_as=str(path))


def verify(path: Path, shown_as: str) -> None:
    """Run ``rerun rrd verify`` on ``path``; a ``SlamvizError`` if it does not pass. (A verifier
    that read the recording as it was written shared the cores with the filter: 0.6 s more at
    1000 landmarks than the 0.13 s it takes after.)

    The child runs in its own session, so a signal sent to our process group does not kill it;
    a stop requested meanwhile ends it and raises ``Stopped`` (nothing is in place yet)."""
    with tempfile.TemporaryFile("w+") as log:
        child = subprocess.Popen(
            [*rerun_command(), "rrd", "verify", str(path)],
            stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True,
        )
        try:
            while not _exited(child):
                check_requests()
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
        log.seek(0)
        output = log.read()
    if child.returncode != 0 or "1 file verified" not in output:
        if reason := unwritable(path):  # the footer did not fit
            raise cannot_write(shown_as, reason)
        first = (output.strip().splitlines() or ["no output"])[0]  # the first problem found, not the count
        raise SlamvizError(f"{shown_as}: the recording failed verification ({first}); nothing written")


def _exited(child: subprocess.Popen) -> bool:
    try:
        child.wait(timeout=POLL_S)
    except subprocess.TimeoutExpired:
        return False
    return True


def answering(url: str) -> None:
    """A ``SlamvizError`` unless something accepts connections where ``url`` points (Rerun itself
    would drop every message and exit 0); a URL Rerun cannot read is left for it to name."""
    if why := refused_at(url):
        raise SlamvizError(f"--connect: nothing answers at {url} ({why}): start a viewer there (rerun), or "
                           "record to a file with --save")


def refused_at(url: str) -> str | None:
    """Why nothing accepts connections where the gRPC ``url`` points, or None (also for a URL that
    names no host and port: Rerun names what is wrong with it)."""
    parts = urllib.parse.urlsplit(url)
    try:
        host, port = parts.hostname, parts.port
    except ValueError:  # a port out of range: Rerun names it
        return None
    if not parts.scheme.startswith("rerun") or host is None or port is None:
        return None
    return refusal(host, port, CONNECT_S)


def rerun_binary() -> str | None:
    """The ``rerun`` executable that ships with rerun-sdk, if it is where rerun_cli keeps it."""
    folder = Path(rerun_cli.__file__).parent
    for binary in (folder / "Rerun.app" / "Contents" / "MacOS" / "Rerun", folder / "rerun", folder / "rerun.exe"):
        if binary.is_file():
            return str(binary)
    return None


def rerun_command() -> list[str]:
    """The ``rerun`` command-line tool, run directly when it can be found (its Python launcher,
    ``python -m rerun_cli``, costs another interpreter start)."""
    binary = rerun_binary()
    return [binary] if binary else [sys.executable, "-m", "rerun_cli"]


@dataclass(frozen=True)
class Target:
    """Where a recording goes: Rerun's sink flags (``rr.script_add_args``), ``--bind`` and ``--port``, as the
    CLI read them."""

    save: str | None = None
    connect: bool = False
    url: str | None = None
    serve: bool = False
    stdout: bool = False
    headless: bool = False
    bind: str = LOCAL
    port: int | None = None  # --port, with --serve

    def chosen(self) -> list[str]:
        """The sink flags given."""
        return [flag for flag in ("save", "connect", "serve", "stdout") if getattr(self, flag)]


@contextlib.contextmanager
def open_recording(
    target: Target, blueprint: rrb.Blueprint, default_path: Path
) -> Iterator[tuple[rr.RecordingStream, str | None]]:
    """The stream ``target`` asks for, and the file it writes.

    ``--save FILE`` writes through ``recording_file``. With no flag a viewer is spawned when a
    display is available; otherwise (or with ``--headless``) ``default_path`` is written.
    ``--serve`` keeps serving once the block is done, until SIGTERM or Ctrl-C.
    """
    chosen = target.chosen()
    if len(chosen) > 1:
        raise SlamvizError(f"choose one sink, not {' and '.join('--' + c for c in chosen)}")
    save_to = target.save
    if not chosen and (target.headless or not display_available()):
        save_to = str(default_path)
    if save_to:
        with recording_file(save_to, blueprint) as rec:
            yield rec, save_to
        return
    if (stop := StopRequests.current()) is not None:
        stop.streamed = True
    rec = new_stream()
    with contextlib.ExitStack() as stack:
        if target.stdout:
            stack.enter_context(_dying_on_a_closed_pipe())
            stack.enter_context(pumped(rec, sys.stdout.fileno(), _stdout_failure))
            rec.send_blueprint(blueprint)
        elif target.serve:
            stack.enter_context(serving(rec, blueprint, target.bind, rerun_command(), display_available(), target.port))
        elif target.connect:
            answering(target.url or DEFAULT_URL)
            try:
                rec.connect_grpc(target.url, default_blueprint=blueprint)
            except RuntimeError as exc:  # Rerun's word on a bad URL: one line, no traceback
                raise SlamvizError(f"--url {target.url}: {exc}".replace("\n", " ")) from None
        else:
            rr.spawn(recording=rec, default_blueprint=blueprint, executable_path=rerun_binary())
        if not target.stdout:  # the pump closes its stream itself
            stack.callback(rec.disconnect)
        yield rec, None
        if target.serve:
            until_stopped()


@contextlib.contextmanager
def _dying_on_a_closed_pipe() -> Iterator[None]:
    """SIGPIPE's default action while streaming to stdout: when the reader goes (``| head``) the
    process ends at once at the pump's next write, as other Unix tools do, instead of an EPIPE
    error. Nothing is left half-written: a stream has no temporary file."""
    if not hasattr(signal, "SIGPIPE"):  # Windows
        yield
        return
    previous = signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    try:
        yield
    finally:
        signal.signal(signal.SIGPIPE, previous)


def _stdout_failure(pump: Pump) -> SlamvizError:
    """The one line for a stream to stdout whose writes failed (a full device, a file-size limit)."""
    outcome = "the stream was cut short" if pump.written else "nothing written"
    return SlamvizError(f"stdout: cannot write there: {pump.error.strerror}; {outcome}")


def write_recording(
    target: Target, blueprint: rrb.Blueprint, default_path: Path, log: Callable[[rr.RecordingStream], None]
) -> str | None:
    """``log`` into the stream ``open_recording`` opens, stopping cleanly on SIGTERM / Ctrl-C;
    returns the file written, if any."""
    with StopRequests() as stop, open_recording(target, blueprint, default_path) as (rec, written):
        log(rec)
        stop.check()
    stop.check()
    return written


def display_available() -> bool:
    """Whether a viewer window could open here."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
