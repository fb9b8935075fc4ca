"""A viewer that stays open across runs (``play --watch``), and a new recording in it for each run."""

from __future__ import annotations

import contextlib
import gc
import urllib.parse
import uuid
from collections.abc import Iterator

import rerun as rr
import rerun_bindings

from slamviz.errors import SlamvizError
from slamviz.sinks.rerun.output import (
    DEFAULT_URL,
    Target,
    answering,
    display_available,
    new_stream,
    rerun_binary,
    rerun_command,
)
from slamviz.sinks.rerun.serve import GRPC_PORT, serving_proxy


def refuse_files(target: Target) -> None:
    """A ``SlamvizError`` for a sink that is one file or one stream: the loop's tries go to a viewer."""
    if target.save or target.stdout or target.headless:
        flag = "--save" if target.save else "--stdout" if target.stdout else "--headless"
        raise SlamvizError(f"play --watch sends every try to a viewer that stays open: drop {flag} (the viewer is "
                           "spawned on this display, or give --connect or --serve)")


@contextlib.contextmanager
def live_viewer(target: Target) -> Iterator[str]:
    """The gRPC URL of the viewer ``target`` names: ``--connect``'s (one already running), a
    ``--serve``d web viewer (ended with the block), or a viewer spawned on this display (left
    open: it is the user's window)."""
    refuse_files(target)
    if target.connect:
        url = target.url or DEFAULT_URL
        _check_url(url)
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


def release_streams() -> None:
    """Free the threads and buffers of the recording streams no longer referenced, as ``rr.init``
    does before a new recording (each stream's batcher threads outlive its last reference in
    Rerun 0.41: a lecture-long ``--watch`` grew by two threads and ~3 MB a try)."""
    gc.collect()  # a try's stream is held in reference cycles (the recorder's bound methods)
    rerun_bindings.flush_and_cleanup_orphaned_recordings()


def _check_url(url: str) -> None:
    """Rerun's form of a viewer's URL, said before the first try (Rerun would say it at each)."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or parts.path != "/proxy" or not parts.netloc:
        raise SlamvizError(f"--url {url}: expected a viewer's gRPC address, rerun+http://HOST:PORT/proxy")


@contextlib.contextmanager
def live_stream(url: str, name: str) -> Iterator[rr.RecordingStream]:
    """A new recording named ``name`` in the viewer at ``url``; flushed to it when the block ends.
    Rerun's word on a URL it cannot use, or on a viewer that went away during the block, is a
    ``SlamvizError``."""
    rec = new_stream(recording_id=str(uuid.uuid4()))
    try:
        rec.connect_grpc(url)
    except RuntimeError as exc:
        raise SlamvizError(f"--url {url}: {exc}".replace("\n", " ")) from None
    rec.send_recording_name(name)
    try:
        yield rec
    finally:
        try:
            rec.flush()
        except RuntimeError as exc:  # "gRPC connection severed": the viewer ended meanwhile
            raise SlamvizError(f"play --watch: the viewer at {url} went away during the try ({exc}); "
                               "stopped watching") from None
        finally:
            rec.disconnect()
