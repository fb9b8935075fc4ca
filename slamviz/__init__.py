"""slamviz: see how 2D landmark EKF-SLAM thinks, step by step, in Rerun.

The Python API (README, "Python API")::

    import slamviz
    data = slamviz.load("data/data.txt", truth="data/truth.txt")
    rec = slamviz.record(data)           # a rerun.RecordingStream: rec.notebook_show()

Names are imported on first use, so ``import slamviz`` (and the core alone) loads neither
Rerun nor argparse.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: public name -> the module that defines it
_HOMES = {
    "load": "slamviz.dataset",
    "Dataset": "slamviz.core.records",
    "FilterConfig": "slamviz.core.filters",
    "Sigmas": "slamviz.core.models.course",
    "Filter": "slamviz.core.filters",
    "EkfSlam": "slamviz.core.filters",
    "filter_for": "slamviz.core.filters",
    "run": "slamviz.api",
    "record": "slamviz.api",
    "explore": "slamviz.explore",
    "landmark_errors": "slamviz.core.evaluation",
    "Sink": "slamviz.sinks",
    "SlamvizError": "slamviz.errors",
}

__all__ = [
    "Dataset", "EkfSlam", "Filter", "FilterConfig", "Sigmas", "Sink", "SlamvizError", "__version__", "explore",
    "filter_for", "landmark_errors", "load", "record", "run",
]

if TYPE_CHECKING:
    from slamviz.api import record, run
    from slamviz.core.evaluation import landmark_errors
    from slamviz.core.filters import EkfSlam, Filter, FilterConfig, filter_for
    from slamviz.core.models.course import Sigmas
    from slamviz.core.records import Dataset
    from slamviz.dataset import load
    from slamviz.errors import SlamvizError
    from slamviz.explore import explore
    from slamviz.sinks import Sink


def __getattr__(name: str) -> object:
    if name not in _HOMES:
        raise AttributeError(f"module 'slamviz' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
