"""The filters: the ``Filter`` protocol, its configuration, and the variants by name.

Adding a filter variant: a module beside ``ekf.py`` with a class that follows ``Filter`` (taking
a ``FilterConfig`` and the data's ``Models``), plus one line in ``FILTERS``. Association is not a
variant but a layer in front of any of them (``associating.Associating``), chosen by
``FilterConfig.association``.
"""

from __future__ import annotations

import dataclasses

from slamviz.core.errors import SlamvizError
from slamviz.core.filters.associating import Associating
from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.protocol import CROSS_COV_MODES, UPDATE_MODES, Filter, FilterConfig
from slamviz.core.models import models_for
from slamviz.core.records import Dataset

__all__ = [
    "CROSS_COV_MODES", "FILTERS", "UPDATE_MODES", "Associating", "EkfSlam", "Filter", "FilterConfig", "association_method",
    "filter_for",
]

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
    method = association_method(dataset, config)
    engine = FILTERS[form](config, models_for(dataset, config.sigmas))
    if method == "known":
        return engine
    return Associating(engine, dataclasses.replace(config.association, method=method))


def association_method(dataset: Dataset, config: FilterConfig) -> str:
    """The association a run uses: ``config``'s, with "auto" read as the data's own ids where
    every measurement has them ("known") and "jcbb" where not; a SlamvizError for "known" on scans."""
    method = config.association.method
    if method == "auto":
        return "known" if dataset.identified else "jcbb"
    if method == "known" and not dataset.identified:
        raise SlamvizError(
            f"{dataset.path}: its scans carry no landmark ids, so --association known cannot be used; "
            "choose nn or jcbb (the default)"
        )
    return method
