"""Shared fixtures: paths to the bundled data and to the course files beside the project."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUNDLED_DATA = ROOT / "data" / "data.txt"
BUNDLED_TRUTH = ROOT / "data" / "truth.txt"
SHARED_DATA = ROOT.parent / "shared" / "data"
COURSE_TRUTH = "3,6;3,12;7,8;7,14;11,6;11,12"


@pytest.fixture
def course_file() -> Path:
    """../shared/data/course_data.txt, or a clean skip where it is not beside the project."""
    path = SHARED_DATA / "course_data.txt"
    if not path.is_file():
        pytest.skip(f"{path} is not present")
    return path


def slamviz(*args: str, **kwargs) -> subprocess.CompletedProcess[str]:
    """Run the real command (``python -m slamviz``) and capture its output as text."""
    return subprocess.run(
        [sys.executable, "-m", "slamviz", *args], capture_output=True, text=True, **kwargs
    )
