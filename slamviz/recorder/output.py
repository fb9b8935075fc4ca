"""Where a recording goes: a file written atomically and verified, or a viewer / stream."""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import rerun as rr
import rerun_cli
import rerun.blueprint as rrb

from slamviz.atomic import atomic_path
from slamviz.errors import SlamvizError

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


SINK_FLAGS = ("save", "connect", "serve", "stdout")


@contextlib.contextmanager
def open_recording(
    args: argparse.Namespace, blueprint: rrb.Blueprint, default_path: Path
) -> Iterator[tuple[rr.RecordingStream, str | None]]:
    """The stream Rerun's sink flags (``rr.script_add_args``) ask for, and the file it writes.

    ``--save FILE`` writes through ``recording_file``. With no flag a viewer is spawned when a
    display is available; otherwise (or with ``--headless``) ``default_path`` is written.
    """
    chosen = [flag for flag in SINK_FLAGS if getattr(args, flag)]
    if len(chosen) > 1:
        raise SlamvizError(f"choose one sink, not {' and '.join('--' + c for c in chosen)}")
    save_to = args.save
    if not chosen and (args.headless or not display_available()):
        save_to = str(default_path)
    if save_to:
        with recording_file(save_to, blueprint) as rec:
            yield rec, save_to
        return
    if chosen:
        rec = rr.script_setup(args, APPLICATION_ID, default_blueprint=blueprint)
        rec.set_log_time_enabled(False)
    else:
        rec = new_stream()
        rr.spawn(recording=rec, default_blueprint=blueprint, executable_path=rerun_binary())
    try:
        yield rec, None
    finally:
        rr.script_teardown(args)
        rec.disconnect()


def write_recording(
    args: argparse.Namespace, blueprint: rrb.Blueprint, default_path: Path, log: Callable[[rr.RecordingStream], None]
) -> str | None:
    """``log`` into the stream ``open_recording`` opens, stopping cleanly on SIGTERM / Ctrl-C;
    returns the file written, if any."""
    from slamviz.stopping import StopRequests

    with StopRequests() as stop, open_recording(args, blueprint, default_path) as (rec, written):
        log(rec)
        stop.check()
    stop.check()
    return written


def display_available() -> bool:
    """Whether a viewer window could open here."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
