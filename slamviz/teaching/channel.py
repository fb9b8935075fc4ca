"""The student worker's channel: length-prefixed JSON messages on a socket, read with a deadline.

Nothing that crosses it is unpickled or evaluated: a message is JSON (numbers, strings, lists,
dicts), with a tuple as ``{"tuple": [...]}`` and a numpy array as ``{"shape": [...], "float64":
base64 of its bytes}``, which every numpy version reads (numpy 2's pickles do not load in numpy
1). A frame is a 4-byte big-endian length and that many bytes of UTF-8 JSON, at most
``MAX_MESSAGE``. ``receive`` waits for a whole frame until its deadline, so a peer that sends half
a header and sleeps cannot hold the reader.

Standard library only (numpy imported when an array is met): the worker (``worker.py``, run
under any interpreter, ``check --python``) loads this file by its path.
"""

from __future__ import annotations

import base64
import json
import select
import socket
import struct
import time
from collections.abc import Callable

HEADER = struct.Struct(">I")
MAX_MESSAGE = 64 * 2**20  # bytes: a course filter's arrays are kilobytes
POLL_S = 0.1  # how often a waiting ``receive`` calls its ``poll``


class MalformedMessage(ValueError):
    """What arrived is not a message of this channel (too long, not JSON, not its encoding)."""


def send(sock: socket.socket, message: object) -> None:
    """``message`` (numbers, strings, tuples, lists, dicts, numpy arrays) as one frame."""
    data = json.dumps(plain(message)).encode("utf-8")
    sock.sendall(HEADER.pack(len(data)) + data)


def receive(sock: socket.socket, deadline: float | None = None, poll: Callable[[], None] | None = None) -> object:
    """The next message; ``TimeoutError`` once ``time.monotonic()`` passes ``deadline`` before
    it is whole, ``EOFError`` when the peer has closed, ``MalformedMessage`` for anything else.
    ``poll`` is called every ``POLL_S`` while it waits (it may raise: a stop requested)."""
    (size,) = HEADER.unpack(_exactly(sock, HEADER.size, deadline, poll))
    if size > MAX_MESSAGE:
        raise MalformedMessage(f"a message of {size} bytes (at most {MAX_MESSAGE})")
    try:
        return arrays(json.loads(_exactly(sock, size, deadline, poll).decode("utf-8")))
    except (ValueError, TypeError, KeyError) as exc:
        raise MalformedMessage(f"not a message of the worker's channel ({type(exc).__name__}: {exc})") from None


def plain(value: object) -> object:
    """``value`` in the channel's JSON form (module docstring); numpy scalars as Python numbers."""
    if isinstance(value, tuple):
        return {"tuple": [plain(v) for v in value]}
    if isinstance(value, list):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if type(value).__module__ == "numpy":
        if type(value).__name__ == "ndarray":
            data = value.astype("float64").tobytes()
            return {"shape": list(value.shape), "float64": base64.b64encode(data).decode("ascii")}
        return value.item()
    return value


def arrays(value: object) -> object:
    """``plain``'s inverse: tuples and numpy float arrays again."""
    if isinstance(value, list):
        return [arrays(v) for v in value]
    if not isinstance(value, dict):
        return value
    if set(value) == {"tuple"}:
        return tuple(arrays(v) for v in value["tuple"])
    if set(value) == {"shape", "float64"}:
        import numpy as np

        data = base64.b64decode(value["float64"], validate=True)
        return np.frombuffer(data, dtype=np.float64).reshape([int(n) for n in value["shape"]]).copy()
    return {k: arrays(v) for k, v in value.items()}


def _exactly(sock: socket.socket, n: int, deadline: float | None, poll: Callable[[], None] | None) -> bytes:
    """``n`` bytes from ``sock``, however the peer splits them, within ``deadline``."""
    chunks, got = [], 0
    while got < n:
        while deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            if select.select([sock], [], [], left if poll is None else min(left, POLL_S))[0]:
                break
            if poll is not None:
                poll()
        chunk = sock.recv(min(n - got, 2**20))
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)
