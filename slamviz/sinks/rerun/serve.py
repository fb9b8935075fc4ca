"""``--serve``: the recording on a gRPC server and Rerun's web viewer, both on one address
(127.0.0.1, this machine only, unless ``--bind`` says otherwise), until SIGTERM or Ctrl-C."""

from __future__ import annotations

import contextlib
import ipaddress
import re
import socket
import subprocess
import sys
import tempfile
import time
import webbrowser
from collections.abc import Iterator
from dataclasses import dataclass
from urllib.parse import quote

import rerun as rr
import rerun.blueprint as rrb

from slamviz.core.net import refusal
from slamviz.errors import SlamvizError
from slamviz.sinks.console import say
from slamviz.sinks.rerun.lifetime import dies_with_parent, end
from slamviz.sinks.stopping import StopRequests

LOCAL = "127.0.0.1"
GRPC_PORT, WEB_PORT = 9876, 9090  # Rerun's defaults; with --port N: N and N + 1
POLL_S = 0.05  # how often the starting web viewer is looked at
START_S = 20.0  # how long it may take to listen
ANSI = re.compile(r"\x1b\[[0-9;]*m")


@dataclass(frozen=True)
class Addresses:
    """Where ``--serve`` listens: the page on ``web_port``, the recordings' gRPC server on ``grpc_port``."""

    bind: str
    host: str  # the name the page is reached by, bracketed for IPv6
    web_port: int
    grpc_port: int

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{self.host}:{self.grpc_port}/proxy"

    @property
    def origins(self) -> list[str]:
        """The page reads the gRPC server from the browser: allow its origin (Rerun allows localhost's
        and 127.0.0.1's); on every interface the page is reached by whatever name the machine has."""
        unspecified = ipaddress.ip_address(self.bind).is_unspecified
        return [f"http://{'*' if unspecified else self.host}:{self.web_port}"]


def addresses(bind: str, port: int | None) -> Addresses:
    """``--bind`` and ``--port``'s addresses (Rerun's default ports without ``port``), both free."""
    address = ipaddress.ip_address(bind)
    web_port, grpc_port = (WEB_PORT, GRPC_PORT) if port is None else (port, port + 1)
    for taken in (grpc_port, web_port):
        _check_free(bind, taken)
    host = socket.gethostname() if address.is_unspecified else str(address)
    return Addresses(bind, f"[{host}]" if ":" in host else host, web_port, grpc_port)


@contextlib.contextmanager
def serving(
    rec: rr.RecordingStream, blueprint: rrb.Blueprint, bind: str, rerun: list[str], browser: bool,
    port: int | None = None,
) -> Iterator[None]:
    """Serve ``rec`` on address ``bind`` only, and say where and to whom: the gRPC server in this
    process (``rr.GrpcServerSink``), Rerun's web viewer from the command line tool (``rerun``, its
    argv) with its ``--bind``, since ``rr.serve_web_viewer`` listens on every interface whatever
    is asked. ``port``: the page's, and the gRPC server takes the next (Rerun's defaults without).
    ``browser``: also open the page."""
    where = addresses(bind, port)
    grpc_bind = f"[{bind}]" if ipaddress.ip_address(bind).version == 6 else bind  # it is written before ":port"
    rec.set_sinks(rr.GrpcServerSink(bind_ip=grpc_bind, port=where.grpc_port, cors_allow_origin=where.origins),
                  default_blueprint=blueprint)
    with _web_viewer(rerun, where, [where.grpc_url], browser):
        yield


@contextlib.contextmanager
def serving_proxy(bind: str, rerun: list[str], browser: bool, port: int | None = None) -> Iterator[str]:
    """Rerun's web viewer and its own gRPC server, both on ``bind`` (``port`` as ``serving``'s), for
    recordings sent one after another (``play --watch``): the server keeps each for the pages opened
    later, up to its memory limit (``rerun --server-memory-limit``, 1 GiB). Yields the URL a
    recording is sent to from this machine."""
    where = addresses(bind, port)
    source = ["--port", str(where.grpc_port), *(f"--cors-allow-origin={o}" for o in where.origins)]
    with _web_viewer(rerun, where, source, browser):
        reach = _reachable(bind)
        yield f"rerun+http://{f'[{reach}]' if ':' in reach else reach}:{where.grpc_port}/proxy"


def until_stopped() -> None:
    """Keep serving until SIGTERM or Ctrl-C, which end the serve: the run is complete, no error."""
    with contextlib.ExitStack() as stack:
        stop = StopRequests.current() or stack.enter_context(StopRequests())
        stop.wait()


def _reach(address: ipaddress.IPv4Address | ipaddress.IPv6Address) -> str:
    """Who can read what is served on ``address``."""
    if address.is_loopback:
        return "to this machine only (--bind ADDR opens them to a network)"
    if address.is_unspecified:
        return "to the whole network: anyone who can reach this machine can read the recording"
    return f"to the network of {address}: anyone who can reach that address can read the recording"


def _check_free(bind: str, port: int) -> None:
    """A clear error now if ``bind:port`` is taken or not this machine's (Rerun would only log it)."""
    family = socket.AF_INET6 if ipaddress.ip_address(bind).version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((bind, port))
        except OSError as exc:
            raise SlamvizError(f"--serve: cannot listen on {bind} port {port}: {exc.strerror}") from None


@contextlib.contextmanager
def _web_viewer(rerun: list[str], where: Addresses, source: list[str], browser: bool) -> Iterator[None]:
    """``rerun --serve-web`` on ``where``, showing ``source`` (its arguments: a gRPC URL, or its
    own server's flags), once it listens; say where and to whom; end it with the block."""
    viewer = _started_web_viewer(rerun, where, source)
    try:
        url = f"http://{where.host}:{where.web_port}/?url={quote(where.grpc_url, safe='')}"
        say(f"slamviz: serving the web viewer (port {where.web_port}) and the recording (gRPC, port {where.grpc_port}) "
            f"on {where.bind}, {_reach(ipaddress.ip_address(where.bind))}; Ctrl-C stops\nslamviz: open {url}", sys.stderr)
        if browser:
            webbrowser.open(url)
        yield
    finally:
        end(viewer, grace=5)


def _reachable(bind: str) -> str:
    """An address of this machine that ``bind`` listens on (a loopback one for every interface)."""
    address = ipaddress.ip_address(bind)
    return ("::1" if address.version == 6 else LOCAL) if address.is_unspecified else bind


def _started_web_viewer(rerun: list[str], where: Addresses, source: list[str]) -> subprocess.Popen:
    """``rerun --serve-web`` on ``where``, showing ``source``, once it listens."""
    reach = _reachable(where.bind)
    with tempfile.TemporaryFile("w+") as log:
        viewer = subprocess.Popen(
            [*rerun, "--serve-web", "--bind", where.bind, "--web-viewer-port", str(where.web_port), *source],
            stdin=subprocess.DEVNULL, stdout=log, stderr=log, preexec_fn=dies_with_parent,  # a SIGKILL too
        )
        deadline = time.monotonic() + START_S
        while refusal(reach, where.web_port, POLL_S):
            if viewer.poll() is not None or time.monotonic() > deadline:
                viewer.kill()
                viewer.wait()
                log.seek(0)
                last = (ANSI.sub("", log.read()).strip().splitlines() or ["no output"])[-1]
                raise SlamvizError(f"--serve: the web viewer did not start ({last})")
            time.sleep(POLL_S)
    return viewer
