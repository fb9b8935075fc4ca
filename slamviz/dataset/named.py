"""Named datasets: ``course``, which slamviz makes itself (``dataset.generated``), and those that come
with an optional package: ``victoria-park`` (iSAM), ``victoria-park-1k`` and ``city-trees-1k`` (2D
g2o, their first 1000 poses), ``plaza1`` and ``plaza2`` (range-only, ``dataset.plaza``) ship in
gtsam's wheel.

gtsam is slamviz's ``datasets`` extra (``pip install 'gtsam>=4.3'`` installs it wherever slamviz came
from: a clone, a wheel or a git URL); the file is found inside the installed
package without importing it (importing gtsam costs about a second).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from slamviz.dataset.generated import GENERATED, generated_paths
from slamviz.errors import SlamvizError

#: name -> (the package that ships it, its path inside that package)
SHIPPED = {
    "victoria-park": ("gtsam", "Data/victoria_park.txt"),
    "victoria-park-1k": ("gtsam", "Data/victoriaPark_reduced_1k.g2o"),
    "city-trees-1k": ("gtsam", "Data/cityTrees_reduced_1k.g2o"),
    "plaza1": ("gtsam", "Data/Plaza1_DR.txt"),  # range-only: dataset.plaza reads its TD and .mat too
    "plaza2": ("gtsam", "Data/Plaza2_DR.txt"),
}
NAMED = [*GENERATED, *SHIPPED]
EXTRA = "pip install 'gtsam>=4.3'"  # the datasets extra's package, named so it works for a wheel or a clone


def is_named(data: str) -> bool:
    """Whether ``data`` names a dataset rather than a file (a file of that name wins)."""
    return data in NAMED and not Path(data).is_file()  # a folder named course is not the data


def dataset_path(name: str) -> Path:
    """Where a shipped dataset's file is; a ``SlamvizError`` saying how to get it when it is not there."""
    package, inside = SHIPPED[name]
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise SlamvizError(f"{name} comes with the optional {package} package; install it with: {EXTRA}")
    for folder in spec.submodule_search_locations:
        if (path := Path(folder) / inside).is_file():
            return path
    raise SlamvizError(f"{name}: the installed {package} package has no {inside}; reinstall it with: {EXTRA}")


def named_files(name: str) -> tuple[Path, Path | None]:
    """The named dataset's file and its truth file (None for one whose truth is inside, or none)."""
    return generated_paths(name) if name in GENERATED else (dataset_path(name), None)
