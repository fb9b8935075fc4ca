"""The package as a new user meets it: metadata that tells the truth, a source distribution that
builds the wheel and runs its own tests, a wheel that installs into a fresh venv outside the tree
and plays ``course`` from another folder, on every Python it claims that this machine has."""

from __future__ import annotations

import glob
import shutil
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

from conftest import ROOT
from rrd import entities, verify

import slamviz

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
#: the Pythons the classifiers claim: each gets a fresh venv where this machine has it
PYTHONS = [c.rsplit(" :: ", 1)[1] for c in PYPROJECT["classifiers"] if c.count("::") == 2 and "Python :: 3." in c]
#: the sdist's own tests, run against the installed wheel: the core's numerics and formats
SDIST_TESTS = ["tests/test_engine.py", "tests/test_jacobians.py", "tests/test_dataset.py", "tests/test_named_datasets.py"]


def interpreter(version: str) -> str:
    """A working ``python{version}``: on PATH, else pyenv's; a visible skip where there is none."""
    found = [shutil.which(f"python{version}"), *sorted(glob.glob(str(Path.home() / f".pyenv/versions/{version}.*/bin/python{version}")))]
    for candidate in filter(None, found):
        if subprocess.run([candidate, "-c", "import venv"], capture_output=True).returncode == 0:  # not a dead shim
            return candidate
    pytest.skip(f"python{version} is not on this machine: the new-user path is not tried on it")


@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> tuple[Path, Path]:
    """``python -m build``: the sdist, and the wheel built from the unpacked sdist."""
    out = tmp_path_factory.mktemp("dist")
    result = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    (sdist,), (wheel,) = out.glob("*.tar.gz"), out.glob("*.whl")
    return sdist, wheel


def test_the_version_is_one(dists):
    assert PYPROJECT["version"] == slamviz.__version__
    assert dists[1].name == f"slamviz-{slamviz.__version__}-py3-none-any.whl"


def test_the_wheel_metadata_is_complete_and_true(dists):
    with zipfile.ZipFile(dists[1]) as wheel:
        info = f"slamviz-{slamviz.__version__}.dist-info"
        metadata = Parser().parsestr(wheel.read(f"{info}/METADATA").decode())
        assert f"{info}/licenses/LICENSE" in wheel.namelist()
        assert not [n for n in wheel.namelist() if n.startswith(("tests/", "data/", "docs/"))]
    assert metadata["Requires-Python"] == ">=3.11"  # rerun-sdk 0.41's own floor
    assert metadata["License-Expression"] == "MIT" and metadata["License-File"] == "LICENSE"
    assert "Programming Language :: Python :: 3.11" in metadata.get_all("Classifier")
    assert "slam" in metadata["Keywords"].split(",") and metadata["Author"]
    assert set(metadata.get_all("Provides-Extra")) >= {"datasets", "notebook", "cluster", "docs", "test"}
    assert any(r.startswith("rerun-sdk==0.41") for r in metadata.get_all("Requires-Dist"))


def test_twine_accepts_both(dists):
    result = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *map(str, dists)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_sdist_holds_its_tests_data_docs_and_license(dists):
    with tarfile.open(dists[0]) as sdist:
        names = {n.split("/", 1)[1] for n in sdist.getnames() if "/" in n}
    assert {"LICENSE", "mkdocs.yml", "docs_hooks/cli_reference.py", "data/data.txt", "data/truth.txt", "examples/tour.ipynb", "docs/index.md",
            "tests/conftest.py", "tests/students.py", "tests/inprocess.py", "tests/rrd.py"} <= names
    assert not [n for n in names if "__pycache__" in n or n.startswith(("recordings/", ".venv/"))]


@pytest.mark.slow  # a fresh venv each: pip installs numpy, scipy and rerun-sdk (from its cache: about a minute)
@pytest.mark.parametrize("python", PYTHONS)
def test_a_new_user_installs_the_wheel_and_plays_course_from_another_folder(dists, python, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([interpreter(python), "-m", "venv", str(venv)], check=True)
    install = subprocess.run([venv / "bin" / "pip", "install", "-q", str(dists[1]), "pytest"], capture_output=True, text=True)
    assert install.returncode == 0, install.stderr[-3000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "SLAMVIZ_CACHE": str(tmp_path / "cache")}
    played = subprocess.run([venv / "bin" / "slamviz", "play", "course", "--save", "x.rrd"], cwd=elsewhere, env=env,
                            capture_output=True, text=True)
    assert played.returncode == 0 and "59 records processed; wrote x.rrd" in played.stdout, played.stderr
    assert verify(elsewhere / "x.rrd").returncode == 0
    assert {"/world/robot/trajectory", "/world/landmarks/estimates", "/world/landmarks/truth/cross"} <= entities(
        elsewhere / "x.rrd"
    )  # the run and its truth, from the cache's files

    with tarfile.open(dists[0]) as sdist:
        sdist.extractall(tmp_path / "sdist", filter="data")
    (source,) = (tmp_path / "sdist").iterdir()
    shutil.rmtree(source / "slamviz")  # its tests run against the installed wheel, not the source beside them
    tests = subprocess.run([venv / "bin" / "pytest", "-q", "-p", "no:cacheprovider", *SDIST_TESTS], cwd=source,
                           env=env, capture_output=True, text=True)
    assert tests.returncode == 0, tests.stdout[-3000:]
    assert " passed" in tests.stdout.splitlines()[-1] and "failed" not in tests.stdout.splitlines()[-1]


def test_an_older_python_is_refused_by_pip_not_by_a_failed_build(dists, tmp_path):
    """The metadata's floor is the dependencies' (rerun-sdk 0.41 needs 3.11): 3.10 gets pip's one clear refusal."""
    venv = tmp_path / "venv"
    subprocess.run([interpreter("3.10"), "-m", "venv", str(venv)], check=True)
    install = subprocess.run([venv / "bin" / "pip", "install", "--no-deps", str(dists[1])], capture_output=True, text=True)
    assert install.returncode != 0 and "requires a different Python" in install.stderr and ">=3.11" in install.stderr
