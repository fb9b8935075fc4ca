"""Render a recording with the real Rerun viewer, headless, to a PNG (figures for a write-up).

Needs a Vulkan driver; on Debian a CPU one is ``apt-get install libvulkan1 mesa-vulkan-drivers``.
"""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_path
from slamviz.sinks.rerun.output import rerun_binary

LOAD_TIMEOUT_S = 60.0
SETTLE_S = 4.0  # the viewer's start-up notices fade and the first frame is painted
NO_RENDERER = (
    "no renderer available: the headless Rerun viewer needs a Vulkan driver "
    "(on Debian: apt-get install libvulkan1 mesa-vulkan-drivers)"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Send this process's stderr (inherited by the viewer it spawns) to /dev/null meanwhile:
    the viewer logs start-up notices and, without a driver, a panic; we report in one line."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def snapshot(recording: Path, output: Path, *, step: int | None, view: str | None) -> str:
    """Save the stored blueprint's layout (or one view of it) at ``step``; returns the view shown."""
    if not recording.is_file():
        raise SlamvizError(f"{recording}: expected a recording file, found no such file")
    with _quiet_stderr():
        return _render(recording, output, step, view)


def _render(recording: Path, output: Path, step: int | None, view: str | None) -> str:
    from rerun.experimental import ViewerClient

    try:
        client = ViewerClient.spawn(
            headless=True,
            port=_free_port(),
            hide_welcome_screen=True,
            executable_path=rerun_binary(),
        )
    except Exception as exc:  # the viewer reports a missing adapter in many ways
        raise SlamvizError(f"{NO_RENDERER} ({type(exc).__name__})") from None
    with client:
        try:
            client.open(str(recording.resolve()))
            deadline = time.monotonic() + LOAD_TIMEOUT_S
            while client.get_state().loading:
                if time.monotonic() > deadline:
                    raise SlamvizError(f"{recording}: the viewer did not finish loading it")
                time.sleep(0.1)
            if step is not None:
                client.set_time("step", sequence=step, play_state="paused")
            views = {v.name: v for v in client.get_state().views}
            chosen = None
            if view is not None:
                matches = [v for name, v in views.items() if name.lower().startswith(view.lower())]
                if not matches:
                    raise SlamvizError(
                        f"--view {view!r}: no such view; the recording has {', '.join(sorted(views))}"
                    )
                chosen = matches[0]
            time.sleep(SETTLE_S)
            with atomic_path(output) as tmp:
                client.save_screenshot(
                    str(tmp.resolve()), view_id=None if chosen is None else chosen.view_id
                )
                if not tmp.stat().st_size:
                    raise SlamvizError(f"{output}: the viewer saved an empty screenshot")
        except RuntimeError as exc:
            if "Deadline" in str(exc):  # the viewer is there but still painting
                raise SlamvizError(
                    f"{recording}: the viewer did not answer in time: a big recording paints slowly on a "
                    "CPU renderer; try one view (--view Current)"
                ) from None
            raise SlamvizError(f"{NO_RENDERER}: {exc}") from None
        except (ConnectionError, OSError) as exc:
            raise SlamvizError(f"{NO_RENDERER}: {exc}") from None
    return "the whole layout" if chosen is None else chosen.name
