"""Studies on a cluster: --executor dask://HOST:PORT and ray://HOST:PORT give the same numbers as
local processes (each run's noise is seeded by its index), and a bad or unreachable executor is
one line."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest
from conftest import foreground, free_port, machine_lock, signal_group, slamviz
from students import student_file

from slamviz.core.net import refusal
from slamviz.errors import SlamvizError
from slamviz.studies import pool
from slamviz.studies.pool import LOCAL, Executor, executor_for, parallel_map

STUDY = ("consistency", "loop", "--landmarks", "8", "--steps", "12", "--runs", "4", "--json")


@pytest.mark.parametrize(
    "spec, expected",
    [
        ("local", LOCAL),
        ("dask://10.0.0.2:8786", Executor("dask", "10.0.0.2:8786")),
        ("ray://[::1]:10001", Executor("ray", "[::1]:10001")),
    ],
)
def test_executor_specs(spec, expected):
    assert executor_for(spec) == expected and str(expected) == spec


@pytest.mark.parametrize("spec", ["dask", "dask://host", "spark://h:1", "ray://:10001", "ray://h:port"])
def test_a_bad_executor_is_refused(spec):
    with pytest.raises(SlamvizError, match="expected local, dask://HOST:PORT or ray://HOST:PORT"):
        executor_for(spec)


def test_a_bad_executor_on_the_command_line_is_one_line():
    result = slamviz(*STUDY, "--executor", "spark://h:1")
    assert result.returncode == 2 and "expected local, dask://HOST:PORT or ray://HOST:PORT" in result.stderr
    assert "Traceback" not in result.stderr


def test_an_unreachable_dask_scheduler_is_one_line():
    pytest.importorskip("distributed")
    result = slamviz(*STUDY, "--executor", f"dask://127.0.0.1:{free_port()}")
    assert result.returncode == 2 and "no Dask scheduler answers there" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


CLIENTS = {"dask": ("distributed", "Dask scheduler"), "ray": ("ray", "Ray client server")}
# Ray's client refuses to start without a token before it connects anywhere; with one, it connects.
A_TOKEN = {**os.environ, "RAY_AUTH_TOKEN": "0" * 32}


SILENT = {  # what each says of an endpoint that never answers: ours after 15 s, Ray's own after its 30 s
    "dask": "something accepts connections there, but no Dask scheduler answered within 15 s",
    "ray": "Ray's client did not connect: ray client connection timeout",
}


@pytest.mark.slow  # each waits out its deadline: ours, 15 s (16-19 s in all), and Ray's own, 30 s
@pytest.mark.parametrize("scheme", CLIENTS)
def test_an_endpoint_that_accepts_but_never_answers_is_one_line_within_its_deadline(scheme):
    """Dask's own timeout waited for ever there; Ray's gave up after 30 s and warned in two more
    lines (a real Ray head can take past 15 s to start a session, so its deadline is Ray's own)."""
    module, _ = CLIENTS[scheme]
    pytest.importorskip(module)
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()  # the kernel accepts connections; nothing ever answers them
        start = time.monotonic()
        result = slamviz(*STUDY, "--executor", f"{scheme}://127.0.0.1:{silent.getsockname()[1]}", timeout=120,
                         env=A_TOKEN)
    assert time.monotonic() - start < 60
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert SILENT[scheme] in result.stderr


@pytest.mark.parametrize("scheme", CLIENTS)
def test_nothing_listening_is_said_at_once_whatever_else_the_client_would_say(scheme):
    """Ray's client once answered a closed port with a paragraph about tokens (#26 item 21)."""
    module, server = CLIENTS[scheme]
    pytest.importorskip(module)
    port = free_port()
    result = slamviz(*STUDY, "--executor", f"{scheme}://127.0.0.1:{port}", timeout=60, env=A_TOKEN)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"slamviz: --executor {scheme}://127.0.0.1:{port}: no {server} answers there (Connection refused)"
    ]


def test_nothing_listening_and_no_ray_token_says_that_a_head_does_not_start_without_one(tmp_path):
    """Ray 2.61's `ray start --head` refuses to start without a token (its default is token
    authentication); a user who ran it so saw only "no Ray client server answers"."""
    ray = pytest.importorskip("ray")
    if importlib.util.find_spec("ray._private.authentication") is None:
        pytest.skip(f"Ray {ray.__version__} has no token authentication")
    port = free_port()
    tokenless = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH_")} | {"HOME": str(tmp_path)}
    result = slamviz(*STUDY, "--executor", f"ray://127.0.0.1:{port}", timeout=60, env=tokenless)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    assert result.stderr.startswith(f"slamviz: --executor ray://127.0.0.1:{port}: no Ray client server answers there "
                                    f"(Connection refused); this Ray ({ray.__version__}) requires a token and none is set")
    assert "the same RAY_AUTH_TOKEN" in result.stderr and "RAY_AUTH_MODE=disabled" in result.stderr


def test_a_dask_scheduler_whose_workers_are_gone_is_one_line(monkeypatch):
    """It waited for ever, silently: at the start of a study, and when the last worker left mid-run."""
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(pool, "WORKERS_S", 1.0)
    monkeypatch.setattr(pool, "POLL_S", 0.5)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        address = cluster.scheduler_address.removeprefix("tcp://")
        dask = Executor("dask", address)
        gone = f"--executor dask://{address}: the Dask scheduler there has no workers (none joined within 1 s)"
        threading.Timer(1.0, cluster.scale, (0,)).start()  # mid-run: the task goes back to waiting
        with pytest.raises(SlamvizError, match=re.escape(gone)):
            list(parallel_map(time.sleep, [30], executor=dask))
        with pytest.raises(SlamvizError, match=re.escape(gone)):  # and from the start
            list(parallel_map(abs, [1], executor=dask))


@pytest.fixture
def dask_processes(tmp_path):
    """A scheduler and a worker (with its nanny) in processes of their own: their address and the
    scheduler's process, which a test may kill."""
    dask = shutil.which("dask", path=str(Path(sys.executable).parent))
    if dask is None or importlib.util.find_spec("distributed") is None:
        pytest.skip("dask's distributed scheduler is not installed")
    port = free_port()
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        for _ in range(300):  # the scheduler's port open (the first study waits for the worker itself)
            if not refusal("127.0.0.1", port, 1.0):
                break
            time.sleep(0.1)
        yield f"127.0.0.1:{port}", scheduler
    finally:
        scheduler.kill()
        os.killpg(worker.pid, signal.SIGKILL)  # the nanny and the worker process it started
        for process in (scheduler, worker):
            process.wait(timeout=30)


def test_a_killed_dask_worker_and_a_lost_scheduler_are_one_line_each(dask_processes):
    """A task that kills every worker it runs on (KilledWorker) and a scheduler that dies mid-run
    gave a traceback each, the second after the client's own traceback of its reconnection."""
    address, scheduler = dask_processes
    dask = Executor("dask", address)
    # the worker up first: a task that kills it while its nanny is still starting it ends the nanny
    # ("Nanny failed to start worker process"), and then no worker is left to name KilledWorker
    assert list(parallel_map(abs, [-1], executor=dask)) == [1]
    with pytest.raises(SlamvizError, match=re.escape(f"--executor dask://{address}: the workers running a task died "
                                                     "(4 tries, KilledWorker")):
        list(parallel_map(os._exit, [3], executor=dask))
    assert list(parallel_map(abs, [-1], executor=dask)) == [1]  # the nanny has started a worker again
    threading.Timer(1.0, scheduler.kill).start()
    with pytest.raises(SlamvizError, match=re.escape(f"--executor dask://{address}: a task was cancelled "
                                                     "(scheduler-connection-lost)")):
        list(parallel_map(time.sleep, [30], executor=dask))


def test_a_ray_failure_is_one_line(monkeypatch):
    """A raylet that died gave a page of LocalRayletDiedError traceback; every error of Ray's own
    (not a run's) is now one line. Ray's client is replaced by one whose every result is that error."""
    ray = pytest.importorskip("ray")
    monkeypatch.setattr(pool, "_connect_ray", lambda ray, address: None)
    monkeypatch.setattr(ray, "remote", lambda fn: types.SimpleNamespace(remote=lambda *args: object()))
    monkeypatch.setattr(ray, "cluster_resources", lambda: {"CPU": 2.0})
    monkeypatch.setattr(ray, "shutdown", lambda: None)

    def died(ref):
        raise ray.exceptions.LocalRayletDiedError()

    monkeypatch.setattr(ray, "get", died)
    with pytest.raises(SlamvizError) as raised:
        list(parallel_map(abs, [1], executor=Executor("ray", "127.0.0.1:10001")))
    assert str(raised.value) == ("--executor ray://127.0.0.1:10001: Ray lost a run: The task's local raylet died. "
                                 "Check raylet.out for more information.")


def test_a_local_worker_process_that_dies_is_one_line():
    with pytest.raises(SlamvizError, match=r"^a worker process died during a run \(killed by a signal, or out of memory\)$"):
        list(parallel_map(os._exit, [3], workers=1))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGHUP], ids=["SIGINT", "SIGHUP"])
def test_a_terminal_signal_to_the_process_group_stops_local_runs_at_once_and_quietly(signum):
    """Ctrl-C or a closed terminal reaches every process of the group: the workers leave it to the
    parent, which ends the runs still going (30 s each) instead of waiting for them, and nothing
    but the parent prints (no worker's traceback, no warning of multiprocessing's tracker)."""
    code = ("import signal, sys, time\nfrom slamviz.studies.pool import parallel_map\n"
            "signal.signal(signal.SIGHUP, lambda *a: sys.exit(129))\n"
            "try:\n"
            "    list(parallel_map(time.sleep, [0, 30, 30, 30], workers=2, tick=lambda: print('running', flush=True)))\n"
            "except KeyboardInterrupt:\n    sys.exit(130)\n")
    with foreground(code) as runs:
        assert runs.stdout.readline() == "running\n"  # the first run is done, the others under way
        time.sleep(1.0)  # the second worker in its run too, on a slow machine
        stderr, took = signal_group(runs, signum)
    assert (runs.returncode, stderr) == (128 + signum, "")
    assert took < 10

@pytest.fixture(scope="module")
def dask_scheduler():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        yield cluster.scheduler_address.removeprefix("tcp://")


def test_a_consistency_study_on_dask_equals_the_local_one(dask_scheduler):
    local = slamviz(*STUDY, "--workers", "2")
    remote = slamviz(*STUDY, "--executor", f"dask://{dask_scheduler}")
    assert local.returncode == remote.returncode == 0, remote.stderr
    assert json.loads(remote.stdout) == json.loads(local.stdout)


def test_a_sweep_and_a_class_on_dask(dask_scheduler, tmp_path):
    sweep = ("sweep", "data/data.txt", "--param", "sigma_r=0.05,0.08,0.2", "--json", "--headless")
    local = slamviz(*sweep, "--save", str(tmp_path / "a.rrd"))
    remote = slamviz(*sweep, "--save", str(tmp_path / "b.rrd"), "--executor", f"dask://{dask_scheduler}")
    assert local.returncode == remote.returncode == 0, remote.stderr
    assert json.loads(remote.stdout) == json.loads(local.stdout)
    good, bad = student_file(tmp_path), student_file(tmp_path, "noise_not_rotated")
    graded = slamviz("check", str(good), str(bad), "--json", "--executor", f"dask://{dask_scheduler}")
    verdicts = [s["verdict"] for s in json.loads(graded.stdout)["submissions"]]
    assert graded.returncode == 1 and verdicts == ["passed", "failed"]


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    pytest.importorskip("ray")
    ray = shutil.which("ray", path=str(Path(sys.executable).parent))
    if ray is None:
        pytest.skip("the ray command is not installed")
    with machine_lock("ray"):  # the docs' cluster recipe starts a head of its own and ends with ray stop
        yield from _ray_cluster(ray, tmp_path_factory)


def _ray_cluster(ray: str, tmp_path_factory):
    port, client_port = free_port(), 10001  # Ray's own client port: its helpers take ports near others
    with socket.socket() as probe:
        if probe.connect_ex(("127.0.0.1", client_port)) == 0:
            pytest.skip("port 10001 (Ray's client server) is in use")
    start = [
        ray,
        "start",
        "--head",
        f"--port={port}",
        f"--ray-client-server-port={client_port}",
        "--num-cpus=2",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={tmp_path_factory.mktemp('ray')}",
    ]
    token = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(16)}  # Ray's token authentication, on
    started = subprocess.run(start, capture_output=True, text=True, timeout=180, env=token)
    if started.returncode != 0:
        pytest.fail(f"ray start failed: {started.stderr[-500:]}")
    warm_up = "import ray; ray.init(address='ray://127.0.0.1:%d'); ray.shutdown()" % client_port
    for _ in range(5):  # a just-started head's first client sessions may fail while its agents start
        if subprocess.run([sys.executable, "-c", warm_up], capture_output=True, timeout=120, env=token).returncode == 0:
            break
    try:
        yield f"127.0.0.1:{client_port}", token
    finally:
        subprocess.run([ray, "stop", "--force"], capture_output=True, timeout=120, env=token)


@pytest.mark.slow  # a Ray cluster's start and first tasks: 18 to 95 s on 2 cores
def test_a_consistency_study_on_ray_equals_the_local_one(ray_cluster):
    address, token = ray_cluster
    local = slamviz(*STUDY, "--workers", "2")
    remote = slamviz(*STUDY, "--executor", f"ray://{address}", env=token)
    assert local.returncode == remote.returncode == 0, remote.stderr[-2000:]
    assert json.loads(remote.stdout) == json.loads(local.stdout)


@pytest.mark.slow  # the Ray cluster's start, then a task run on three workers in turn
def test_a_ray_task_that_kills_its_workers_is_one_line(ray_cluster):
    address, token = ray_cluster
    code = ("import os\nfrom slamviz.errors import SlamvizError\nfrom slamviz.studies.pool import Executor, parallel_map\n"
            "try:\n    list(parallel_map(os._exit, [3], executor=Executor('ray', %r)))\n"
            "except SlamvizError as exc:\n    print(exc)" % address)
    said = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=token).stdout
    assert said == f"--executor ray://{address}: Ray lost a run: The worker died unexpectedly while executing this task. " \
                   "Check python-core-worker-*.log files for more information.\n"
