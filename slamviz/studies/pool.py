"""Where independent runs execute: local worker processes, a Dask scheduler or a Ray cluster.

``--executor local`` (the default) spawns processes here; ``dask://HOST:PORT`` sends the runs to a
running Dask distributed scheduler, ``ray://HOST:PORT`` to a Ray cluster's client server. The
workers there need slamviz installed (the same version) and, for ``check``, the submissions at the
same paths. Results come back in order, each as soon as it and those before it are done (a progress
bar counts them), and each run's randomness is its own (seeded by its index), so a study gives the
same numbers wherever it runs. An executor that fails (a worker killed, a cluster without workers,
a connection lost) is one line, a ``SlamvizError``; a run's own error is raised as the run raised it.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TypeVar

from slamviz.core import threads
from slamviz.core.net import refusal
from slamviz.errors import SlamvizError

T = TypeVar("T")
SCHEMES = ("dask", "ray")
INSTALL = "pip install 'dask[distributed]' 'ray[client]'"  # the cluster extra's packages: right for a wheel or a clone
CONNECT_S, HANDSHAKE_S = 10.0, 5.0  # a Dask scheduler's connection, then its first answer
#: A Dask cluster's wait for a worker, at the start and whenever a result is late by ``POLL_S``: its
#: tasks are submitted first, so an adaptive cluster scaled to none starts one meanwhile.
WORKERS_S, POLL_S = 30.0, 5.0
#: A Ray client's session: a busy head's client server can take past 15 s to start one (seen in CI
#: beside a second busy process), and Ray's own timeout for an endpoint that never answers is 30 s.
RAY_SESSION_S = 45.0
LOG = logging.getLogger(__name__)  # -v: where the runs execute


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
    tick: Callable[[], object] | None = None,
) -> Iterator[T]:
    """``fn(*args) for args in zip(*iterables)`` on ``executor``, yielded in order, ``tick()``
    called as each arrives. Locally in ``workers`` processes (default: one per core), spawned, not
    forked, so none inherits the parent's threads (Rerun's among them); on a cluster as one task per
    item (``workers`` and ``chunksize`` are the scheduler's business there). Every worker's BLAS
    runs on one thread (``threads.pin``): the workers themselves use the cores."""
    if executor.scheme != "local":
        argsets = [(fn, *args) for args in zip(*iterables)]  # zip first: an iterable may be endless
        results = (_on_dask if executor.scheme == "dask" else _on_ray)(_pinned_call, argsets, executor.address)
    else:
        results = _on_processes(fn, iterables, workers, chunksize)
    for result in results:
        if tick is not None:
            tick()
        yield result


def _on_processes(fn: Callable[..., T], iterables: tuple[Iterable, ...], workers: int | None, chunksize: int) -> Iterator[T]:
    """``pool.map`` in spawned processes, a worker that died (killed, out of memory) one line.

    A terminal's Ctrl-C and hang-up reach the whole process group; they are the parent's to
    answer, so the workers are started with them blocked, and ignore them. The parent, stopped or
    failed, ends the runs still going (SIGTERM: they need no cleaning up) rather than wait for them."""
    workers = workers or (getattr(os, "process_cpu_count", None) or os.cpu_count)() or 1  # the pool's own default
    LOG.info("runs on local: %d worker processes", workers)
    context = multiprocessing.get_context("spawn")
    with _blocked(TERMINAL_SIGNALS):  # multiprocessing's tracker starts with the pool's queues
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_start)
    with pool:
        try:
            with _blocked(TERMINAL_SIGNALS):  # the workers start as map submits every item; a signal
                results = pool.map(fn, *iterables, chunksize=chunksize)  # held back arrives just below
            yield from results
        except BrokenProcessPool:
            raise SlamvizError(f"a worker process died during a run (killed by a signal, or out of memory{_unguarded()})") from None
        except BaseException:  # a stop, a run's error, or the caller done early
            _end_workers(pool)
            raise


TERMINAL_SIGNALS = {signal.SIGINT, signal.SIGHUP}
MANAGER_S = 5.0  # at most, for the pool's manager thread to see its terminated workers go


@contextmanager
def _blocked(signals: set[signal.Signals]) -> Iterator[None]:
    """``signals`` held back in this thread (and in the processes it starts) for the block."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _worker_start() -> None:
    """A local worker: BLAS on one thread (``threads.pin``), the terminal's signals ignored."""
    threads.pin()
    for s in TERMINAL_SIGNALS:
        signal.signal(s, signal.SIG_IGN)  # discards one pending since the worker started
    signal.pthread_sigmask(signal.SIG_UNBLOCK, TERMINAL_SIGNALS)


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel the runs not started, end the running ones (Python 3.14 has this as
    ``terminate_workers``; before it, the pool's processes are ended one by one) and wait for the
    pool's manager thread to see them go: left running, it closes its wake-up pipe while Python's
    exit writes to it ("Exception ignored ... Bad file descriptor", once in about 12 stops here)."""
    processes = list((pool._processes or {}).values())  # shutdown forgets them, and the thread
    manager = pool._executor_manager_thread
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    if manager is not None:
        manager.join(MANAGER_S)


def _unguarded() -> str:
    """A hint for a run started from a script, whose workers each import it first (spawn): a
    call at the script's top level, not under ``if __name__ == "__main__":``, fails there."""
    main = sys.modules.get("__main__")
    if getattr(main, "__file__", None) is None or getattr(main, "__spec__", None) is not None:
        return ""  # an interactive session, a notebook, python -m: not a script imported again
    return (f"; from a script such as {os.path.basename(main.__file__)}, call slamviz under "
            "if __name__ == \"__main__\": each worker process imports the script first")


def _pinned_call(fn: Callable[..., T], *args) -> T:
    """``fn(*args)`` with the worker's BLAS on one thread (a cluster's workers get no initializer)."""
    threads.pin()
    return fn(*args)


def _on_dask(fn: Callable[..., T], argsets: list[tuple], address: str) -> Iterator[T]:
    """One Dask task per item (``Client.map``, not pure: each run is its own), results in order."""
    try:
        from distributed import Client
    except ImportError:
        raise SlamvizError(f"--executor dask://{address} needs dask's distributed scheduler: {INSTALL}") from None
    with _silenced("distributed"), _dask_client(Client, address) as client:
        futures = client.map(fn, *[list(column) for column in zip(*argsets)], pure=False)
        workers = _dask_workers(client, address)
        LOG.info("runs on dask://%s: %d worker%s, %d threads", address, len(workers), "s" * (len(workers) != 1),
                 sum(workers.values()))
        for future in futures:
            yield _dask_result(client, future, address)


@contextmanager
def _silenced(name: str) -> Iterator[None]:
    """The logger ``name`` and those below it (each may have its own level) quiet meanwhile: a lost
    scheduler is one line of ours, not the client's traceback of its attempts to reconnect."""
    names = [n for n in list(logging.root.manager.loggerDict) if n == name or n.startswith(f"{name}.")]
    levels = {logger: logger.level for logger in map(logging.getLogger, names)}
    for logger in levels:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in levels.items():
            logger.setLevel(level)


def _dask_client(Client, address: str):
    """A client of the scheduler at ``address``, connected within the deadline (``_answered``)."""
    where = f"--executor dask://{address}"
    try:
        return _answered(lambda: Client(f"tcp://{address}", timeout=CONNECT_S, set_as_default=False),
                         address, where, "Dask scheduler", CONNECT_S + HANDSHAKE_S)
    except OSError as exc:
        raise SlamvizError(f"{where}: no Dask scheduler answers there ({type(exc).__name__})") from None


def _dask_workers(client, address: str) -> dict[str, int]:
    """The scheduler's workers and their threads, once it has one: a ``SlamvizError`` when none has
    joined within ``WORKERS_S`` (its tasks would wait for ever) or the scheduler is gone."""
    where = f"--executor dask://{address}"
    try:
        client.wait_for_workers(1, timeout=WORKERS_S)
        return client.nthreads()
    except TimeoutError:
        raise SlamvizError(f"{where}: the Dask scheduler there has no workers (none joined within "
                           f"{WORKERS_S:g} s): start one, e.g. dask worker tcp://{address}") from None
    except OSError as exc:
        raise SlamvizError(f"{where}: lost the connection to the Dask scheduler ({type(exc).__name__})") from None


def _dask_result(client, future, address: str) -> T:
    """``future``'s result, its scheduler checked for workers every ``POLL_S`` it is late; the
    executor's failures (every worker that ran the task died, the task cancelled as the
    connection was lost) one line, the run's own error as the run raised it."""
    from distributed import KilledWorker

    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    while not done.wait(POLL_S):
        _dask_workers(client, address)
    where = f"--executor dask://{address}"
    try:
        return future.result()
    except KilledWorker as exc:
        raise SlamvizError(f"{where}: the workers running a task died ({exc.allowed_failures + 1} tries, KilledWorker: "
                           "the workers' logs say why, e.g. out of memory)") from None
    except CancelledError as exc:
        raise SlamvizError(f"{where}: a task was cancelled ({getattr(exc, 'reason', 'no reason given')})") from None


def _answered(connect: Callable[[], T], address: str, where: str, server: str, deadline: float, hint: str = "") -> T:
    """``connect()``, the connection of a cluster's client, bounded: nothing listening at
    ``address`` is one line at once; something that accepts the connection but never answers
    (Dask's own timeout then waits for ever) is one line after ``deadline`` seconds. The attempt
    runs in a daemon thread, so it cannot hold slamviz's exit. Other errors are raised as
    ``connect`` raised them; ``hint`` ends the line of nothing listening."""
    host, _, port = address.rpartition(":")
    if why := refusal(host.strip("[]"), int(port), CONNECT_S):
        raise SlamvizError(f"{where}: no {server} answers there ({why}){hint}")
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


def _on_ray(fn: Callable[..., T], argsets: list[tuple], address: str) -> Iterator[T]:
    """One Ray task per item (``ray.remote``) through the cluster's client server, results in order;
    Ray's failures (a raylet or worker died, the head went away) one line, a run's own error as
    the run raised it."""
    try:
        import ray
    except ImportError:
        raise SlamvizError(f"--executor ray://{address} needs Ray's client: {INSTALL}") from None
    _connect_ray(ray, address)
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        LOG.info("runs on ray://%s: Ray %s, %g CPU%s", address, ray.__version__, cpus, "s" * (cpus != 1))
        task = ray.remote(fn)
        for ref in [task.remote(*args) for args in argsets]:
            yield ray.get(ref)
    except ray.exceptions.RayTaskError as exc:  # the run's own error, not Ray's wrapping of it
        raise exc.cause if isinstance(exc.cause, SlamvizError) else exc from None
    except (ray.exceptions.RayError, ConnectionError) as exc:
        raise SlamvizError(f"--executor ray://{address}: Ray lost a run: {_first_line(exc)}") from None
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
                      address, f"--executor ray://{address}", "Ray client server", RAY_SESSION_S, _no_token(ray))
            return
        except (ConnectionError, RuntimeError) as exc:
            text = str(exc).strip()
            if attempt + 1 < attempts and "Initialization failure" in text:
                time.sleep(2.0 * (attempt + 1))
                continue
            raise SlamvizError(f"--executor ray://{address}: Ray's client did not connect: {_first_line(exc)}") from None


def _no_token(ray) -> str:
    """The end of the line of no client server answering when this Ray wants a token and has none
    ("" otherwise): its ``ray start --head`` does not start without one either (Ray 2.61 on, token
    authentication is the default; its client then refuses any cluster but one with its token)."""
    try:
        from ray._raylet import AuthenticationMode, AuthenticationTokenLoader, get_authentication_mode
    except ImportError:  # a Ray before 2.52: no token authentication
        return ""
    if get_authentication_mode() != AuthenticationMode.TOKEN:
        return ""
    try:
        if AuthenticationTokenLoader.instance().has_token(ignore_auth_mode=True):
            return ""
    except ray.exceptions.AuthenticationError:  # RAY_AUTH_TOKEN_PATH names no file: no token either
        pass
    return (f"; this Ray ({ray.__version__}) requires a token and none is set here, and its `ray start --head` "
            "does not start without one: give the head and slamviz the same RAY_AUTH_TOKEN "
            "(or RAY_AUTH_MODE=disabled to both)")


def _first_line(exc: BaseException) -> str:
    """The first line of what ``exc`` says (its reason: a timeout, a token, a raylet that died), or its type."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
