"""Where independent runs execute: local worker processes, a Dask scheduler or a Ray cluster.

``--executor local`` (the default) spawns processes here; ``dask://HOST:PORT`` sends the runs to a
running Dask distributed scheduler, ``ray://HOST:PORT`` to a Ray cluster's client server. The
workers there need slamviz installed (the same version) and, for ``check``, the submissions at the
same paths. Results come back in order, and each run's randomness is its own (seeded by its index),
so a study gives the same numbers wherever it runs.
"""

from __future__ import annotations

import multiprocessing
import threading
import time
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import TypeVar

from slamviz.core import threads
from slamviz.core.net import refusal
from slamviz.errors import SlamvizError

T = TypeVar("T")
SCHEMES = ("dask", "ray")
INSTALL = "pip install 'slamviz[cluster]'"
CONNECT_S, HANDSHAKE_S = 10.0, 5.0  # a Dask scheduler's connection, then its first answer
#: A Ray client's session: a busy head's client server can take past 15 s to start one (seen in CI
#: beside a second busy process), and Ray's own timeout for an endpoint that never answers is 30 s.
RAY_SESSION_S = 45.0


@dataclass(frozen=True)
class Executor:
    """``local``, or a scheduler's ``scheme`` and ``address`` (HOST:PORT)."""

    scheme: str = "local"
    address: str = ""

    def __str__(self) -> str:
        return "local" if self.scheme == "local" else f"{self.scheme}://{self.address}"


LOCAL = Executor()


def executor_for(spec: str) -> Executor:
    """``local``, ``dask://HOST:PORT`` or ``ray://HOST:PORT``; a ``SlamvizError`` for anything else."""
    if spec == "local":
        return LOCAL
    scheme, sep, address = spec.partition("://")
    host, colon, port = address.rpartition(":")
    if not sep or scheme not in SCHEMES or not (host and colon and port.isdigit()):
        raise SlamvizError(f"--executor: expected local, dask://HOST:PORT or ray://HOST:PORT, found {spec[:60]!r}")
    return Executor(scheme, address)


def parallel_map(
    fn: Callable[..., T],
    *iterables: Iterable,
    workers: int | None = None,
    chunksize: int = 1,
    executor: Executor = LOCAL,
) -> list[T]:
    """``[fn(*args) for args in zip(*iterables)]`` on ``executor``, in order. Locally in ``workers``
    processes (default: one per core), spawned, not forked, so none inherits the parent's threads
    (Rerun's among them); on a cluster as one task per item (``workers`` and ``chunksize`` are the
    scheduler's business there). Every worker's BLAS runs on one thread (``threads.pin``): the
    workers themselves use the cores."""
    if executor.scheme != "local":
        argsets = [(fn, *args) for args in zip(*iterables)]  # zip first: an iterable may be endless
        return (_on_dask if executor.scheme == "dask" else _on_ray)(_pinned_call, argsets, executor.address)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=threads.pin) as pool:
        return list(pool.map(fn, *iterables, chunksize=chunksize))


def _pinned_call(fn: Callable[..., T], *args) -> T:
    """``fn(*args)`` with the worker's BLAS on one thread (a cluster's workers get no initializer)."""
    threads.pin()
    return fn(*args)


def _on_dask(fn: Callable[..., T], argsets: list[tuple], address: str) -> list[T]:
    """One Dask task per item (``Client.map``, not pure: each run is its own) gathered in order."""
    try:
        from distributed import Client
    except ImportError:
        raise SlamvizError(f"--executor dask://{address} needs dask's distributed scheduler: {INSTALL}") from None
    with _dask_client(Client, address) as client:
        return client.gather(client.map(fn, *[list(column) for column in zip(*argsets)], pure=False))


def _dask_client(Client, address: str):
    """A client of the scheduler at ``address``, connected within the deadline (``_answered``)."""
    where = f"--executor dask://{address}"
    try:
        return _answered(lambda: Client(f"tcp://{address}", timeout=CONNECT_S, set_as_default=False),
                         address, where, "Dask scheduler", CONNECT_S + HANDSHAKE_S)
    except OSError as exc:
        raise SlamvizError(f"{where}: no Dask scheduler answers there ({type(exc).__name__})") from None


def _answered(connect: Callable[[], T], address: str, where: str, server: str, deadline: float) -> T:
    """``connect()``, the connection of a cluster's client, bounded: nothing listening at
    ``address`` is one line at once; something that accepts the connection but never answers
    (Dask's own timeout then waits for ever) is one line after ``deadline`` seconds. The attempt
    runs in a daemon thread, so it cannot hold slamviz's exit. Other errors are raised as
    ``connect`` raised them."""
    host, _, port = address.rpartition(":")
    if why := refusal(host.strip("[]"), int(port), CONNECT_S):
        raise SlamvizError(f"{where}: no {server} answers there ({why})")
    outcome: dict[str, object] = {}

    def attempt() -> None:
        try:
            outcome["client"] = connect()
        except BaseException as exc:  # noqa: BLE001 - raised below, in the caller's thread
            outcome["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True)
    thread.start()
    thread.join(deadline)
    if thread.is_alive():
        raise SlamvizError(f"{where}: something accepts connections there, but no {server} answered "
                           f"within {deadline:g} s")
    if "error" in outcome:
        raise outcome["error"]
    return outcome["client"]


def _on_ray(fn: Callable[..., T], argsets: list[tuple], address: str) -> list[T]:
    """One Ray task per item (``ray.remote``) through the cluster's client server, in order."""
    try:
        import ray
    except ImportError:
        raise SlamvizError(f"--executor ray://{address} needs Ray's client: {INSTALL}") from None
    _connect_ray(ray, address)
    try:
        task = ray.remote(fn)
        return ray.get([task.remote(*args) for args in argsets])
    except ray.exceptions.RayTaskError as exc:  # the run's own error, not Ray's wrapping of it
        raise exc.cause if isinstance(exc.cause, SlamvizError) else exc from None
    finally:
        ray.shutdown()


def _connect_ray(ray, address: str, attempts: int = 4) -> None:
    """``ray.init`` through the client server, bounded (``_answered``) and retried: a busy head's
    client server sometimes fails to start a client's session ("Initialization failure from
    server") and succeeds a moment later."""
    warnings.filterwarnings("ignore", module=r"ray\.")  # its own words for what is said below in one line
    for attempt in range(attempts):
        try:
            _answered(lambda: ray.init(address=f"ray://{address}", logging_level="ERROR", log_to_driver=False),
                      address, f"--executor ray://{address}", "Ray client server", RAY_SESSION_S)
            return
        except (ConnectionError, RuntimeError) as exc:
            text = str(exc).strip()
            if attempt + 1 < attempts and "Initialization failure" in text:
                time.sleep(2.0 * (attempt + 1))
                continue
            first = text.splitlines()[0] if text else type(exc).__name__  # its reason: a timeout, a token
            raise SlamvizError(f"--executor ray://{address}: Ray's client did not connect: {first}") from None
