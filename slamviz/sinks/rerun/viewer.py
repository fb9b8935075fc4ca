"""A headless Rerun viewer with one recording open, driven through its control API
(``rerun.experimental.ViewerClient``): any view shown on its own by a blueprint of its own (so a
view in a tab that is not showing can be captured too), the time paused where asked, and each
picture taken once two captures in a row agree (the viewer has finished painting).

Needs a Vulkan driver; on Debian a CPU one is ``apt-get install libvulkan1 mesa-vulkan-drivers``.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import what_is
from slamviz.sinks.rerun.lifetime import dies_with_parent
from slamviz.sinks.rerun.output import rerun_binary
from slamviz.sinks.stopping import check_requests

NO_RENDERER = (
    "no renderer available: the headless Rerun viewer needs a Vulkan driver "
    "(on Debian: apt-get install libvulkan1 mesa-vulkan-drivers)"
)
RRD_MAGIC = b"RRF2"  # how every .rrd file begins
WINDOW = (1600, 1000)  # the viewer's window, logical points
ZOOM_STEPS = 0  # the viewer's "Zoom in" steps by default: none, the viewer as a user sees it (each costs a relayout)
START_TIMEOUT_S = 20.0
LOAD_TIMEOUT_S = 120.0
GONE_S = 3.0
READ_ERRORS = (RuntimeError, ValueError, OSError)  # what Rerun's reader and Arrow raise on a damaged file
CAPTURES = 12  # at most, waiting for two in a row to agree
#: The viewer's one start-up notice ("Listening for gRPC connections ...") sits at the top right
#: for about two seconds. A view shown alone sits under an empty strip that takes it; a shot of
#: the whole layout waits it out.
NOTICE_S = 2.5
SPACER_SHARE = 0.18


@dataclass(frozen=True)
class ViewInfo:
    """A view of the recording's blueprint: its id, name, class and the container it is in."""

    view_id: str
    name: str
    kind: str
    origin: str


def pick_view(views: list[ViewInfo], name: str) -> ViewInfo:
    """The view called ``name`` (any case); else the one view whose name begins with it. An
    ambiguous or unknown name is a one-line error listing the candidates."""
    wanted = name.lower()
    for candidates in ([v for v in views if v.name.lower() == wanted], [v for v in views if v.name.lower().startswith(wanted)]):
        if len(candidates) == 1:
            return candidates[0]
        if len(candidates) > 1:
            names = ", ".join(repr(v.name) for v in sorted(candidates, key=lambda v: v.name.lower()))
            raise SlamvizError(f"--view {name!r} is ambiguous: it names {names}; give more of the name")
    raise SlamvizError(f"--view {name!r}: no such view; the recording has {', '.join(sorted((v.name for v in views), key=str.lower))}")


def alone(blueprint: dict, view_ids: list[str], columns: int) -> dict:
    """A blueprint showing only ``view_ids`` (in a grid of ``columns``) under an empty strip that
    takes the viewer's notices, every panel hidden; the views keep their own settings."""
    keep = tuple(f"/view/{v}" for v in view_ids)
    out = {k: v for k, v in blueprint.items() if k.startswith(keep)}
    spacer, grid, root = (str(uuid.uuid4()) for _ in range(3))
    out[f"/view/{spacer}"] = {"ViewBlueprint": {"class_identifier": "TextDocument", "display_name": " ", "space_origin": "/__spacer"}}
    out[f"/view/{spacer}/ViewContents"] = {"ViewContents": {"query": "$origin/**"}}
    out[f"/container/{grid}"] = {"ContainerBlueprint": {
        "container_kind": "Grid", "contents": list(keep), "grid_columns": columns, "visible": True,
    }}
    out[f"/container/{root}"] = {"ContainerBlueprint": {
        "container_kind": "Vertical", "contents": [f"/view/{spacer}", f"/container/{grid}"],
        "row_shares": [SPACER_SHARE, 1.0 - SPACER_SHARE], "visible": True,
    }}
    out["/viewport"] = {"ViewportBlueprint": {"root_container": root}}
    for panel in ("/blueprint_panel", "/selection_panel"):
        out[panel] = {"PanelBlueprint": {"state": "Hidden"}}
    timeline = blueprint.get("/time_panel", {}).get("TimePanelBlueprint", {}).get("timeline")
    out["/time_panel"] = {"TimePanelBlueprint": {"state": "Hidden", **({"timeline": timeline} if timeline else {})}}
    return out


def check_whole(recording: Path) -> None:
    """A one-line error unless every message of ``recording`` reads (Rerun's own reader: its frames,
    checksums and Arrow decoding): the viewer would wait for the rest of a file cut short (a full
    disk, a copy stopped) until its load timed out, and draw a damaged one in part without a word.
    A flipped byte inside a value can still pass. A recording without a footer (a stream stopped
    between two messages, a file cut at a message's end) reads whole and is drawn, with a note on
    stderr that its run may go on past its last message: every file slamviz writes has a footer.
    Reading costs about 7 ms per MB."""
    _read(recording, None, lambda batch: None)


def read_batches(recording: Path, content: str) -> list:
    """The record batches of ``recording``'s chunks at ``content``, read with Rerun's reader; a
    ``damaged`` error where they cannot be (a missing footer is ``check_whole``'s to say)."""
    batches: list = []
    _read(recording, content, batches.append)
    return batches


def _read(recording: Path, content: str | None, use) -> None:
    """Every chunk of ``recording`` (at ``content``, if given) decoded and handed to ``use`` as a
    record batch; a missing footer noted on stderr when the whole recording is read."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            stream = RrdReader(str(recording)).stream()
            for chunk in stream if content is None else stream.filter(content=content):
                use(chunk.to_record_batch())
    except READ_ERRORS as exc:
        raise damaged(recording, exc) from None
    if content is None and any("footer" in str(w.message) for w in caught):
        print(f"slamviz: note: {recording} has no footer: its run may go on past its last message "
              "(a stream stopped between two); drawn as it is", file=sys.stderr)


def damaged(recording: Path, exc: Exception) -> SlamvizError:
    """The one-line error for a recording Rerun's reader could not read through."""
    reason = str(exc).split(": ")[-1].strip() or type(exc).__name__
    return SlamvizError(f"{recording}: the recording is cut short or damaged ({reason[:200]}); record it again")


class HeadlessViewer:
    """``with HeadlessViewer(recording) as viewer:`` a headless viewer (its own process, quiet)
    with ``recording`` loaded; ``shoot`` returns PNGs of views at a time."""

    def __init__(self, recording: Path, window: tuple[int, int] = WINDOW, zoom: int = ZOOM_STEPS, read: bool = False) -> None:
        """``read``: the recording was already read through by an earlier viewer of this command."""
        if not recording.is_file():
            raise SlamvizError(f"{recording}: expected a recording file, found {what_is(recording)}")
        with open(recording, "rb") as f:
            if f.read(4) != RRD_MAGIC:  # the viewer would exit on it, which reads like a missing renderer
                raise SlamvizError(f"{recording}: not a Rerun recording (.rrd): it does not begin as one")
        if not read:
            check_whole(recording)
        self.recording = recording
        self.window = window
        self.zoom = zoom
        self._process: subprocess.Popen | None = None

    def __enter__(self) -> HeadlessViewer:
        try:
            self._start()
            self._load()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self._process is not None:
            self._process.terminate()
            try:
                self._process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._process.kill()
            self._process = None

    # -- start-up ----------------------------------------------------------------------------
    def _start(self) -> None:
        from rerun.experimental import ViewerClient

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        command = [rerun_binary() or "rerun", "--headless", "--hide-welcome-screen", "--port", str(port),
                   "--window-size", "x".join(map(str, self.window))]
        env = dict(os.environ, RERUN_APP_ONLY="true", RUST_LOG="off")  # no log notices painted over the views
        try:
            # Its own session: a signal to our process group (Ctrl-C, a CI's timeout) stops us, and we
            # close it; had it died first, that would read as a missing renderer.
            self._process = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                             stderr=subprocess.DEVNULL, preexec_fn=dies_with_parent,
                                             start_new_session=True)
        except OSError as exc:
            raise SlamvizError(f"cannot start the Rerun viewer ({command[0]}): {exc.strerror}") from None
        self.started = time.monotonic()
        deadline = self.started + START_TIMEOUT_S
        while True:
            if self._process.poll() is not None:
                check_requests()  # ended by a stop sent to it as well: the stop is the answer
                raise SlamvizError(NO_RENDERER)  # the viewer exits at once without a graphics adapter
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                check_requests()
                if time.monotonic() > deadline:
                    raise SlamvizError(f"the Rerun viewer did not start within {START_TIMEOUT_S:g} s") from None
                time.sleep(0.05)
        self.client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")

    def _load(self) -> None:
        self._call(self.client.open, str(self.recording.resolve()))
        deadline = time.monotonic() + LOAD_TIMEOUT_S
        while (state := self._call(self.client.get_state)).loading or not state.recordings:
            if time.monotonic() > deadline:
                raise SlamvizError(f"{self.recording}: the viewer did not finish loading it in {LOAD_TIMEOUT_S:g} s")
            time.sleep(0.05)
        recording = next((r for r in state.recordings if r.store_id == state.active_recording), state.recordings[0])
        self.timelines = {t.name: (t.start, t.end) for t in recording.timelines if t.start is not None}
        stored = self._call(self.client.get_blueprint)
        self.blueprint, self.store_id = stored.blueprint, stored.store_id
        self.views = [ViewInfo(v.view_id, v.name, v.view_class, v.origin) for v in state.views]
        for _ in range(self.zoom):
            self._call(self.client.run_command, "ui.zoom_in_ui")

    # -- what the recording has ------------------------------------------------------------------
    @property
    def main_timeline(self) -> str:
        """The timeline the recording's own layout scrubs (``step`` for play, ``pose`` for compare)."""
        named = self.blueprint.get("/time_panel", {}).get("TimePanelBlueprint", {}).get("timeline")
        if named in self.timelines:
            return named
        if not self.timelines:
            raise SlamvizError(f"{self.recording}: the recording has no timeline")
        return next(iter(self.timelines))

    def entity_paths(self) -> list[str]:
        """Every entity path the recording holds."""
        return [e.entity_path for e in self._call(self.client.get_recording_schema, paths_only=True).entities]

    def time_on(self, timeline: str | None, at: int | None) -> tuple[str, int]:
        """(timeline, time): ``timeline`` or the main one; ``at`` or its last time, checked to be in its range."""
        timeline = self.main_timeline if timeline is None else timeline
        if timeline not in self.timelines:
            raise SlamvizError(f"--timeline {timeline!r}: the recording has {', '.join(sorted(self.timelines))}")
        first, last = self.timelines[timeline]
        if at is None:
            return timeline, last
        if not first <= at <= last:
            raise SlamvizError(f"{timeline} {at} is not in the recording: its {timeline} timeline runs from {first} to {last}")
        return timeline, at

    # -- pictures ------------------------------------------------------------------------------
    def shoot(self, views: list[ViewInfo] | None, timeline: str, at: int, columns: int = 3) -> list[bytes]:
        """PNGs of ``views`` shown alone (in a grid), or of the whole stored layout (None), at
        ``at`` on ``timeline``, paused; each taken once two captures in a row agree."""
        if views is None:
            self._call(self.client.set_blueprint, self.blueprint, store_id=self.store_id)
            time.sleep(max(0.0, self.started + NOTICE_S - time.monotonic()))
        else:
            layout = alone(self.blueprint, [v.view_id for v in views], min(columns, len(views)))
            self._call(self.client.set_blueprint, layout, store_id=self.store_id)
        self._call(self.client.set_time, timeline, sequence=at, play_state="paused")
        ids = [None] if views is None else [v.view_id for v in views]
        previous = None
        for _ in range(CAPTURES):
            shots = [self._call(self.client.take_screenshot, view_id) for view_id in ids]
            if shots == previous:
                break
            previous = shots
        return shots

    def _gone(self) -> bool:
        """Whether the viewer has exited (or does within a moment: without a graphics adapter it
        panics a little after it starts listening)."""
        try:
            self._process.wait(timeout=GONE_S)
            return True
        except subprocess.TimeoutExpired:
            return False

    def _call(self, method, *args, **kwargs):
        """A control call, its failures one true line: the viewer gone (no renderer), too slow, or
        what it said; a stop requested meanwhile raises ``Stopped``."""
        try:
            result = method(*args, **kwargs)
            check_requests()  # SIGTERM or Ctrl-C during the call: stop now (the viewer is closed on the way out)
            return result
        except (RuntimeError, ConnectionError, OSError) as exc:
            if self._gone():
                check_requests()
                raise SlamvizError(NO_RENDERER) from None
            text = " ".join(str(exc).split())
            if "Deadline" in text:
                raise SlamvizError(
                    f"{self.recording}: the viewer did not finish painting in time (a big recording paints "
                    "slowly on a CPU renderer; one --view at a time paints less)"
                ) from None
            raise SlamvizError(f"the Rerun viewer refused {method.__name__}: {text[:300]}") from None

