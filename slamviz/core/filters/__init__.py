"""The filters: the ``Filter`` protocol, its configuration, and the variants by name.

Adding a filter variant: a module beside ``ekf.py`` with a class that follows ``Filter`` (taking
a ``FilterConfig``, the data's ``Models`` and the ``jacobians.Jacobians`` its corrections use),
plus one line in ``FILTERS``. Association and
forgetting are not variants but layers in front of any of them (``associating.Associating``,
``forgetting.Forgetful``, both ``layer.Layer``), chosen by ``FilterConfig.association`` and
``FilterConfig.forgetting``.
"""

from __future__ import annotations

import dataclasses
import importlib

from slamviz.core.errors import SlamvizError
from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.forgetting import Forgetful
from slamviz.core.filters.jacobians import JACOBIANS, jacobians_for
from slamviz.core.filters.protocol import (
    CROSS_COV_MODES, FORMS, UPDATE_MODES, Associates, Filter, FilterConfig, Forgets, Forgetting, HoldsAnchors, Linearises, Places, Region, Regional, Scoped, StoresLower,
    Settles, capability, unplaced,
)
from slamviz.core.models import Invertible, Models, models_for
from slamviz.core.models.anchored import Anchoring
from slamviz.core.records import Dataset, Measurement

__all__ = [
    "CROSS_COV_MODES", "FILTERS", "FORMS", "JACOBIANS", "UPDATE_MODES", "Associates", "EkfSlam",
    "Filter", "FilterConfig", "Forgets", "Forgetful", "Forgetting", "HoldsAnchors", "Linearises", "Places", "unplaced", "Region", "Regional", "Scoped", "Settles", "StoresLower",
    "association_method", "capability", "filter_class", "filter_for",
]

#: The variants by name, each "module:class": a run imports only its own (the compressed form's
#: partitioned storage, like the association layer, is not imported by a run that does not use it).
FILTERS = {
    "full": "slamviz.core.filters.ekf:EkfSlam",
    "compressed": "slamviz.core.filters.compressed:CompressedEkf",
    "joseph": "slamviz.core.filters.joseph:JosephEkf",
}
MAX_SCAN_RETURNS = 2000  # a scan's returns that association takes (a lidar's landmarks per scan: tens)


def filter_for(dataset: Dataset, config: FilterConfig = FilterConfig()) -> Filter:
    """A filter of variant ``config.form`` in the motion and measurement models ``dataset`` is
    written in, with the association and forgetting layers the config asks for in front.

    Parameters
    ----------
    dataset : Dataset
        Parsed data (``slamviz.load``); its records choose the models.
    config : FilterConfig
        Noise, initial pose, update options; ``form`` a key of ``FILTERS``.
    """
    method = association_method(dataset, config)
    if method != "known" and config.form == "compressed":
        raise SlamvizError(
            "--form compressed takes the data's landmark ids for now: its gating would need B's covariances "
            "exact during a phase; use --form full (or joseph) with --association nn or jcbb"
        )
    models = models_for(dataset, config.sigmas)
    if method != "known" and not isinstance(models.measurement, Invertible):
        raise SlamvizError(
            f"{dataset.path}: --association {method} needs a sensor one observation of which fixes a landmark; "
            f"one {models.measurement.components[0][0]} puts its landmark anywhere on its sighting ({models.sighting}), "
            "so it can't pair a return by itself: use the data's ids (--association known)"
        )
    _check_jacobians(config, method, models)
    engine = filter_class(config.form)(config, models, jacobians=jacobians_for(config.jacobians, config.initial_pose, dataset))
    if method != "known":
        from slamviz.core.filters.associating import Associating

        _check_scan_sizes(dataset)
        engine = Associating(engine, dataclasses.replace(config.association, method=method))
    if config.forgetting.active:
        engine = Forgetful(engine, config.forgetting)
    return engine


def filter_class(form: str) -> type:
    """The class ``FILTERS`` names for ``form``, imported now."""
    module, name = FILTERS[form].split(":")
    return getattr(importlib.import_module(module), name)


def _check_jacobians(config: FilterConfig, method: str, models: Models) -> None:
    """One line where ``config.jacobians`` can't apply: the ideal EKF's true landmarks are the data's
    ids; the others place each landmark from a point, and an anchored one enters as a line."""
    if config.jacobians != "current" and isinstance(models.measurement, Anchoring):
        raise SlamvizError(
            f"--jacobians {config.jacobians} takes each landmark's Jacobians at the point it was placed at; "
            f"a {models.measurement.components[0][0]}-only landmark enters as its first sighting's locus "
            f"({models.sighting}) and its Jacobians there are its own: use --jacobians current"
        )
    if config.jacobians == "ideal" and method != "known":
        raise SlamvizError(
            f"--jacobians ideal evaluates H at each landmark's true position, which needs the data's ids: "
            f"it can't follow the filter's own association ({method})"
        )


def _check_scan_sizes(dataset: Dataset) -> None:
    """``FILE:LINE`` of the first scan beyond ``MAX_SCAN_RETURNS``, before any work: associating one
    costs returns x landmarks in reach, and an update with its pairs grows with their square."""
    for record in (dataset.first, *dataset.records):
        if isinstance(record, Measurement) and len(record.z) > MAX_SCAN_RETURNS:
            raise SlamvizError(
                f"{dataset.path}:{record.line}: a scan of {len(record.z):,} returns; association (nn, jcbb) "
                f"takes at most {MAX_SCAN_RETURNS:,} per scan"
            )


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
