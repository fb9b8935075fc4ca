"""BLAS threads chosen by the work (core.threads): one thread by default, every core for a big P's
kernels, one thread in workers, and a user's own thread count left alone.

Each case runs in a fresh interpreter: a thread count is process-wide state, and the test process's
own must not leak into (or out of) it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT

from slamviz.core.threads import PARALLEL_FROM, USER_VARIABLES, cores

COUNTS = "from threadpoolctl import threadpool_info\ncounts = lambda: sorted({i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'})\n"


def python(code: str, **env: str) -> object:
    """What ``code`` prints (JSON), run with the environment less the BLAS variables, plus ``env``."""
    clean = {k: v for k, v in os.environ.items() if k not in USER_VARIABLES}
    done = subprocess.run([sys.executable, "-c", COUNTS + code], env={**clean, **env}, capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


needs_cores = pytest.mark.skipif(cores() < 2, reason="one core: every count is 1")


@needs_cores
def test_an_engine_puts_numpy_and_scipy_on_one_thread():
    said = python(
        "import numpy, json\nbefore = counts()\n"
        "from slamviz.core.filters import EkfSlam\nfrom slamviz.core.filters.lower import downdate_lower\n"
        "EkfSlam()\nP = numpy.eye(300); downdate_lower(P, numpy.ones((4, 300)))\n"  # scipy's BLAS now loaded
        "print(json.dumps([before, counts()]))"
    )
    assert said == [[cores()], [1]]


@needs_cores
def test_a_big_kernel_runs_on_every_core_and_one_thread_after():
    said = python(
        "import json\nfrom slamviz.core import threads\nfrom slamviz.core.filters import EkfSlam\n"
        "from slamviz.core.filters.lower import _blas\nEkfSlam(); _blas()\n"
        f"with threads.for_rows({PARALLEL_FROM}):\n    inside = counts()\n"
        f"with threads.for_rows({PARALLEL_FROM - 1}):\n    below = counts()\n"
        "print(json.dumps([inside, below, counts()]))"
    )
    assert said == [[cores()], [1], [1]]


@needs_cores
@pytest.mark.parametrize("variable", ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"])
def test_a_users_thread_count_wins(variable):
    said = python(
        "import json\nfrom slamviz.core import threads\nfrom slamviz.core.filters import EkfSlam\n"
        "from slamviz.core.filters.lower import _blas\nEkfSlam(); _blas()\nsettled = counts()\n"
        f"with threads.for_rows({10 * PARALLEL_FROM}):\n    inside = counts()\n"
        "print(json.dumps([settled, inside]))",
        **{variable: "2"},
    )
    assert said == [[2], [2]]


WORKER = """import os
from threadpoolctl import threadpool_info
from slamviz.core import threads
from slamviz.core.filters import EkfSlam


def counts():
    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})


def worker_counts(_):
    \"\"\"The counts after an engine, inside a big kernel's scope, and what a child inherits.\"\"\"
    EkfSlam()
    settled = counts()
    with threads.for_rows(10 * threads.PARALLEL_FROM):
        inside = counts()
    return [settled, inside, os.environ.get("OPENBLAS_NUM_THREADS")]
"""


@needs_cores
def test_pool_workers_run_on_one_thread_even_for_a_big_p(tmp_path):
    (tmp_path / "blas_worker.py").write_text(WORKER)
    said = python(
        "import json, sys\nsys.path.insert(0, %r)\nfrom slamviz.studies.pool import parallel_map\n"
        "from blas_worker import worker_counts\n"
        "if __name__ == '__main__':\n    print(json.dumps(list(parallel_map(worker_counts, range(2), workers=2))))" % str(tmp_path)
    )
    assert said == [[[1], [1], "1"], [[1], [1], "1"]]


def test_the_student_worker_starts_on_one_thread(tmp_path):
    from slamviz.teaching.student import StudentFilter

    student = tmp_path / "ekf_slam.py"
    student.write_text(
        "import os\nassert os.environ.get('OPENBLAS_NUM_THREADS') == '1', os.environ.get('OPENBLAS_NUM_THREADS')\n"
        + (ROOT / "examples" / "student_ekf.py").read_text()
    )
    clean = {k: os.environ.pop(k) for k in USER_VARIABLES if k in os.environ}
    try:
        with StudentFilter(student) as filter:
            filter.start()  # a StudentFailure ("import") if the assertion failed
    finally:
        os.environ.update(clean)
