"""The filters: the ``Filter`` protocol, its configuration, and the variants by name.

Adding a filter variant: a module beside ``ekf.py`` with a class that follows ``Filter`` (taking
a ``FilterConfig`` and the data's ``Models``), plus one line in ``FILTERS``.
"""

from __future__ import annotations

from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.protocol import CROSS_COV_MODES, UPDATE_MODES, Filter, FilterConfig
from slamviz.core.models import models_for
from slamviz.core.records import Dataset

__all__ = ["CROSS_COV_MODES", "FILTERS", "UPDATE_MODES", "EkfSlam", "Filter", "FilterConfig", "filter_for"]

FILTERS = {"ekf": EkfSlam}


def filter_for(dataset: Dataset, config: FilterConfig = FilterConfig(), form: str = "ekf") -> Filter:
    """A filter of variant ``form`` in the motion and measurement models ``dataset`` is written in.

    Parameters
    ----------
    dataset : Dataset
        Parsed data (``slamviz.load``); its records choose the models.
    config : FilterConfig
        Noise, initial pose and update options.
    form : str
        A key of ``FILTERS``.
    """
    return FILTERS[form](config, models_for(dataset, config.sigmas))
