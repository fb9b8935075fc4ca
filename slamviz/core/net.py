"""Whether something accepts connections at a network address: the probe that tells "nothing
listens there" (one line at once) from "something listens but does not answer" (a deadline)."""

from __future__ import annotations

import socket


def refusal(host: str, port: int, timeout: float) -> str:
    """Why nothing accepted a connection to ``host`` ``port`` within ``timeout`` ("" when something did)."""
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        return exc.strerror or str(exc) or type(exc).__name__
    return ""
