"""Ending a long run cleanly on SIGTERM, Ctrl-C or SIGHUP (its terminal closed), between steps, so
nothing is half-written; and ``commit``, the one moment that decides whether an output was written."""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar

from slamviz.errors import SlamvizError
from slamviz.sinks.base import Sink

if TYPE_CHECKING:
    from typing import Self

WAIT_S = 0.1  # how often ``wait`` looks for a request


class Stopped(SlamvizError):
    """SIGTERM, Ctrl-C or SIGHUP arrived: stop, keep nothing half-written."""

    def __init__(self, signum: int, streamed: bool = False) -> None:
        self.exit_code = 128 + signum
        outcome = "the stream was cut short" if streamed else "no output written"
        super().__init__(f"stopped by {signal.Signals(signum).name}; {outcome}")


def take_over(signals: tuple[signal.Signals, ...], handler: Callable[[int, object], object]) -> dict:
    """``handler`` for each of ``signals`` the process was not started ignoring (``nohup``'s SIGHUP,
    a background job's SIGINT stay ignored); the handlers it replaced, to put back."""
    return {s: signal.signal(s, handler) for s in signals if signal.getsignal(s) != signal.SIG_IGN}


class StopRequests(Sink):
    """Record SIGTERM, SIGINT and SIGHUP instead of raising inside whatever code runs when they
    arrive (Rerun turns exceptions raised inside its logging calls into warnings); ``check`` raises
    ``Stopped`` between steps. As a sink (last in the list) it checks after every step. A signal
    the process was started ignoring stays ignored (``nohup``'s SIGHUP, a background job's SIGINT).

    Once ``commit`` has begun to put an output in place, a request is too late: it is dropped,
    so nothing reports "no output written" about a file that was written."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
    installed: ClassVar[list[StopRequests]] = []  # innermost last: it receives the signals

    def __init__(self) -> None:
        self.signum: int | None = None
        self.committed = False
        self.streamed = False  # the output is a stream (viewer, stdout), not a file
        self.failure: SlamvizError | None = None  # an output's writer failed (``fail``)

    @classmethod
    def current(cls) -> StopRequests | None:
        """The installed requests that receive the signals, if any."""
        return cls.installed[-1] if cls.installed else None

    def requested(self) -> bool:
        return self.signum is not None and not self.committed

    def check(self) -> None:
        if self.failure is not None and not self.committed:
            raise self.failure
        if self.requested():
            raise Stopped(self.signum, self.streamed)

    def fail(self, failure: SlamvizError) -> None:
        """Stop at the next check with ``failure``: an output's writer, in its own thread, failed."""
        if self.failure is None:
            self.failure = failure

    def wait(self) -> None:
        """Block until SIGTERM, Ctrl-C or SIGHUP; the request is answered by returning (it ends a serve)."""
        while not self.requested():
            time.sleep(WAIT_S)
        self.signum = None

    def __enter__(self) -> Self:
        self._previous = take_over(self.SIGNALS, self._note)
        StopRequests.installed.append(self)
        return self

    def __exit__(self, *exc_info: object) -> None:
        StopRequests.installed.remove(self)
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def _note(self, signum: int, frame: object) -> None:
        self.signum = signum

    # -- as a sink ------------------------------------------------------------------------
    def step(self, index: int, step: object, state: object, last: bool) -> None:
        self.check()


def check_requests() -> None:
    """Raise ``Stopped`` if the installed requests hold a signal (nothing installed: no-op)."""
    if (stop := StopRequests.current()) is not None:
        stop.check()


def commit(put_in_place: Callable[[], None]) -> None:
    """Decide an output's outcome: a stop requested before this raises ``Stopped`` and nothing is
    put in place; from here on requests are dropped and ``put_in_place`` (the rename) runs."""
    stop = StopRequests.current()
    if stop is not None:
        stop.check()
        stop.committed = True
    put_in_place()
