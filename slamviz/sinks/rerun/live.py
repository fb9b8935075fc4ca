"""A viewer that stays open across runs (``play --watch``), and a new recording in it for each run."""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Iterator

import rerun as rr

from slamviz.errors import SlamvizError
from slamviz.sinks.rerun.output import DEFAULT_URL, Target, answering, display_available, new_stream, rerun_binary, rerun_command
from slamviz.sinks.rerun.serve import GRPC_PORT, serving_proxy


@contextlib.contextmanager
def live_viewer(target: Target) -> Iterator[str]:
    """The gRPC URL of the viewer ``target`` names: ``--connect``'s (one already running), a
    ``--serve``d web viewer (ended with the block), or a viewer spawned on this display (left
    open: it is the user's window)."""
    if target.save or target.stdout or target.headless:
        flag = "--save" if target.save else "--stdout" if target.stdout else "--headless"
        raise SlamvizError(f"play --watch sends every try to a viewer that stays open: drop {flag} (the viewer is "
                           "spawned on this display, or give --connect or --serve)")
    if target.connect:
        url = target.url or DEFAULT_URL
        answering(url)
        yield url
    elif target.serve:
        with serving_proxy(target.bind, rerun_command(), display_available(), target.port) as url:
            yield url
    elif display_available():
        rr.spawn(port=GRPC_PORT, connect=False, executable_path=rerun_binary())
        yield DEFAULT_URL
    else:
        raise SlamvizError("play --watch: no display here to open a viewer on: start one where you look (rerun) "
                           "and give --connect --url, or --serve and open the page it prints")


@contextlib.contextmanager
def live_stream(url: str, name: str) -> Iterator[rr.RecordingStream]:
    """A new recording named ``name`` in the viewer at ``url``; flushed to it when the block ends."""
    rec = new_stream(recording_id=str(uuid.uuid4()))
    rec.connect_grpc(url)
    rec.send_recording_name(name)
    try:
        yield rec
    finally:
        rec.flush()
        rec.disconnect()
