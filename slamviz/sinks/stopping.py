"""Ending a long run cleanly on SIGTERM or Ctrl-C, between steps, so nothing is half-written."""

from __future__ import annotations

import signal

from slamviz.errors import SlamvizError


class Stopped(SlamvizError):
    """SIGTERM or Ctrl-C arrived: stop, keep nothing half-written."""

    def __init__(self, signum: int) -> None:
        self.exit_code = 128 + signum
        super().__init__(f"stopped by {signal.Signals(signum).name}; no output written")


class StopRequests:
    """Record SIGTERM and SIGINT instead of raising inside whatever code runs when they arrive
    (Rerun turns exceptions raised inside its logging calls into warnings); ``check`` raises
    ``Stopped`` between steps. As a sink (last in the list) it checks after every step."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self.signum: int | None = None

    def check(self) -> None:
        if self.signum is not None:
            raise Stopped(self.signum)

    def __enter__(self) -> StopRequests:
        self._previous = {s: signal.signal(s, self._note) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc_info: object) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def _note(self, signum: int, frame: object) -> None:
        self.signum = signum

    # -- as a sink ------------------------------------------------------------------------
    def start(self, dataset: object) -> None:
        pass

    def step(self, index: int, step: object, state: object, last: bool) -> None:
        self.check()

    def substep(self, innovations: object, state: object) -> None:
        pass

    def finish(self, state: object, errors: object) -> None:
        pass
