"""The motion and measurement models, one module per model, and the registry that picks them.

A dataset names the family its records are written in (``Dataset.model``); ``models_for`` looks
it up here. Adding a model: a module beside these with its functions, two objects that follow
``protocols.MotionModel`` and ``protocols.MeasurementModel`` and a ``Family``, plus one line in
``FAMILIES``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from slamviz.core.models.bearing_only import BEARING_ONLY
from slamviz.core.models.course import COURSE
from slamviz.core.models.protocols import Family, Initialiser, Invertible, MeasurementModel, Models, MotionModel
from slamviz.core.models.range_only import RANGE_ONLY
from slamviz.core.models.relative_pose import RELATIVE_POSE

if TYPE_CHECKING:
    from slamviz.core.models.sigmas import Sigmas
    from slamviz.core.records import Dataset

__all__ = ["FAMILIES", "Family", "Initialiser", "Invertible", "MeasurementModel", "Models", "MotionModel", "family_of", "models_for"]

FAMILIES: dict[str, Family] = {family.name: family for family in (COURSE, RELATIVE_POSE, RANGE_ONLY, BEARING_ONLY)}


def family_of(dataset: Dataset) -> Family:
    """The model family ``dataset``'s records are written in."""
    return FAMILIES[dataset.model]


def models_for(dataset: Dataset, sigmas: Sigmas) -> Models:
    """The models ``dataset``'s records are written in (``sigmas``: the course model's noise)."""
    return family_of(dataset).make(sigmas)
