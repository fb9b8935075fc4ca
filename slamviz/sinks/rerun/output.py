"""Where a recording goes: a file written atomically and verified, or a viewer / stream."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
import rerun_cli

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_path
from slamviz.sinks.stopping import StopRequests

APPLICATION_ID = "slamviz"


def new_stream() -> rr.RecordingStream:
    """A recording stream of application ``slamviz`` that logs on our timelines only."""
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.set_log_time_enabled(False)
    return rec


@contextlib.contextmanager
def recording_file(path: str | os.PathLike[str], blueprint: rrb.Blueprint) -> Iterator[rr.RecordingStream]:
    """Record into a temporary file beside ``path``; rename it into place only when the block
    finished, the footer is written and ``rerun rrd verify`` passes. Otherwise an existing
    file at ``path`` is left untouched."""
    with atomic_path(path) as tmp:
        rec = new_stream()
        rec.save(tmp, default_blueprint=blueprint)
        try:
            yield rec
        finally:
            rec.disconnect()  # closes the file and writes its footer
        verify(tmp, shown_as=str(path))


def verify(path: Path, shown_as: str) -> None:
    """Run ``rerun rrd verify`` on ``path``; a ``SlamvizError`` if it does not pass."""
    result = subprocess.run(
        [*rerun_command(), "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0 or "1 file verified" not in result.stderr:
        last = (result.stderr.strip().splitlines() or ["no output"])[-1]
        raise SlamvizError(f"{shown_as}: the recording failed verification ({last}); nothing written")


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
    """Where a recording goes: Rerun's sink flags (``rr.script_add_args``), as the CLI read them."""

    save: str | None = None
    connect: bool = False
    url: str | None = None
    serve: bool = False
    stdout: bool = False
    headless: bool = False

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
    rec = new_stream()
    if target.stdout:
        rec.stdout(default_blueprint=blueprint)
    elif target.serve:
        rr.serve_web_viewer(open_browser=True, connect_to=rec.serve_grpc(default_blueprint=blueprint))
    elif target.connect:
        rec.connect_grpc(target.url, default_blueprint=blueprint)
    else:
        rr.spawn(recording=rec, default_blueprint=blueprint, executable_path=rerun_binary())
    try:
        yield rec, None
    finally:
        if target.serve:
            _serve_until_interrupted()
        rec.disconnect()


def _serve_until_interrupted() -> None:
    """Keep serving the web viewer until Ctrl-C (as ``rr.script_teardown`` does)."""
    try:
        while True:
            time.sleep(1)
    except KeyboardInterrupt:
        print("Ctrl-C received. Exiting.")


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
