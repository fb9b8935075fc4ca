"""slamviz: see how 2D landmark EKF-SLAM thinks, step by step, in Rerun.

The Python API (docs/api.md)::

    import slamviz
    data = slamviz.load("course")        # a file, or a named dataset (this one with its truth)
    rec = slamviz.record(data)           # a rerun.RecordingStream: rec.notebook_show()

The public names (``help(slamviz.NAME)`` for one in full):

    load             a data file or a named dataset, parsed into a Dataset
    Dataset          the parsed records, k landmarks and the truth, if any
    FilterConfig     every setting of a run: noise, initial pose, update mode, association, form
    Sigmas           the model's noise standard deviations: motion x, y, alpha; sensor beta, r
    Filter           the protocol every filter follows: initialise, predict, update, x and P
    EkfSlam          the EKF-SLAM filter; its state x and covariance P are read-only views
    filter_for       the filter a FilterConfig asks for, in the models of a Dataset
    run              a filter over a dataset, one step result per record
    record           a run logged for the Rerun viewer: a RecordingStream, or an .rrd file
    snapshot         a recording rendered to a PNG by the headless Rerun viewer
    explore          notebook sliders on the sigmas and the update mode, over the inline viewer
    sweep            a dataset filtered once per value of each setting, runs in parallel
    landmark_errors  each mapped landmark's Euclidean and Mahalanobis distance from its truth
    errors_table     those errors as the table ``slamviz eval`` prints
    Sink             the base class of what consumes a run's steps
    SlamvizError     an error the user can fix (slamviz.errors: DataError, ConfigError, ...)

Names are imported on first use, so ``import slamviz`` (and the core alone) loads neither
Rerun nor argparse. ``dir(slamviz)`` lists them. There is no ``__all__``: pydoc would print
every listed name's whole documentation into ``help(slamviz)``.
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
    "snapshot": "slamviz.api",
    "explore": "slamviz.explore",
    "sweep": "slamviz.api",
    "landmark_errors": "slamviz.core.evaluation",
    "errors_table": "slamviz.api",
    "Sink": "slamviz.sinks",
    "SlamvizError": "slamviz.errors",
}

if TYPE_CHECKING:  # "X as X": each re-exported, for type checkers and linters (there is no __all__)
    from slamviz.api import errors_table as errors_table, record as record, run as run
    from slamviz.api import snapshot as snapshot, sweep as sweep
    from slamviz.core.evaluation import landmark_errors as landmark_errors
    from slamviz.core.filters import EkfSlam as EkfSlam, Filter as Filter, FilterConfig as FilterConfig
    from slamviz.core.filters import filter_for as filter_for
    from slamviz.core.models.course import Sigmas as Sigmas
    from slamviz.core.records import Dataset as Dataset
    from slamviz.dataset import load as load
    from slamviz.errors import SlamvizError as SlamvizError
    from slamviz.explore import explore as explore
    from slamviz.sinks import Sink as Sink


def __getattr__(name: str) -> object:
    if name not in _HOMES:
        raise AttributeError(f"module 'slamviz' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*_HOMES, "__version__"])
