"""Rerun's file writer writes into a pipe; a thread of ours copies the pipe to the real output.

Rerun must never meet a failed write: after one (a full disk, a file-size limit, /dev/full) its
logging calls block for good, and SIGTERM with them. The pump keeps draining the pipe whatever the
output does, keeps the first error, and makes it the run's answer at the next step. Waits for the
output go through ``select`` with a short timeout, so a stop can abandon an output that does not
read (a stuck pipe reader) and the run still ends.
"""

from __future__ import annotations

import contextlib
import os
import select
import stat
import threading
from collections.abc import Callable, Iterator

import rerun as rr

from slamviz.errors import SlamvizError
from slamviz.sinks.stopping import StopRequests, check_requests

POLL_S = 0.05  # how often a blocked wait looks for a stop
ABANDON_S = 2.0  # the wait for an abandoned pump to read to the end of the pipe (it writes nothing more)
READ_BYTES = 1 << 16


class Pump(threading.Thread):
    """Copy the pipe ``source`` to the file descriptor ``output`` until end of file."""

    def __init__(self, source: int, output: int, failure: Callable[[Pump], SlamvizError]) -> None:
        super().__init__(name="slamviz-pump", daemon=True)
        self.source, self.output, self.failure = source, output, failure
        self.regular = stat.S_ISREG(os.fstat(output).st_mode)  # never blocks: no need to wait
        self.error: OSError | None = None
        self.written = 0  # bytes that reached the output
        self.abandoned = False
        self.stop = StopRequests.current()

    def run(self) -> None:
        try:
            while data := os.read(self.source, READ_BYTES):
                if self.error is None and not self.abandoned:
                    self._write(memoryview(data))
        finally:
            os.close(self.source)

    def _write(self, data: memoryview) -> None:
        try:
            while data and not self.abandoned:
                if not self.regular and not select.select([], [self.output], [], POLL_S)[1]:
                    continue
                n = os.write(self.output, data if self.regular else data[: select.PIPE_BUF])
                self.written += n
                data = data[n:]
        except OSError as exc:
            self.error = exc
            if self.stop is not None:
                self.stop.fail(self.failure(self))

    def finish(self) -> None:
        """Wait for the end of the pipe (answering stops meanwhile); the output's failure, if any."""
        while self.is_alive():
            self.join(POLL_S)
            check_requests()
        if self.error is not None:
            raise self.failure(self)


@contextlib.contextmanager
def pumped(rec: rr.RecordingStream, output: int, failure: Callable[[Pump], SlamvizError]) -> Iterator[None]:
    """Point ``rec`` at a pump into ``output`` for the block; then flush it, close it, and raise
    ``failure(pump)`` if the output failed. On an exception (in the block, or a stop while the
    pump writes the last of the pipe) the output is abandoned first, so closing the stream cannot
    wait on it."""
    source, sink = os.pipe()
    pump = Pump(source, output, failure)
    pump.start()
    try:
        rec.save(f"/dev/fd/{sink}")  # Rerun opens its own descriptor of the pipe
    finally:
        os.close(sink)
    try:
        yield
        _flush(rec)
        rec.disconnect()  # closes Rerun's end of the pipe: the pump reads the end of file
        pump.finish()  # a stop may come meanwhile
    except BaseException:
        pump.abandoned = True
        rec.disconnect()  # a no-op where the block's end already did it
        # Its last write ended before the caller closes ``output``: a descriptor's number is
        # reused by the next open, and a late write would land in that file.
        pump.join(ABANDON_S)
        raise


def _flush(rec: rr.RecordingStream) -> None:
    """Wait for Rerun to hand every message to the pipe, answering stops meanwhile."""
    while True:
        try:
            rec.flush(timeout_sec=POLL_S)
            return
        except RuntimeError:  # not yet
            check_requests()
