"""Plain-text renderings of runs and their evaluation, for the console."""

from __future__ import annotations

import numpy as np

from slamviz.dataset import Dataset
from slamviz.engine import EkfSlam, FilterConfig
from slamviz.evaluation import LandmarkErrors
from slamviz.filter_models import RELATIVE_POSE_FORMATS
from slamviz.models import Matrix


def run_header(dataset: Dataset, config: FilterConfig) -> str:
    """One line naming the data and the filter settings."""
    if dataset.format in RELATIVE_POSE_FORMATS:
        sigmas = "noise from each line of the file"
    else:
        sigmas = ", ".join(f"{name}={value:g}" for name, value in config.sigmas.as_dict().items())
    return (
        f"{dataset.path}: {dataset.k} landmarks, {len(dataset.records)} records after the first "
        f"line ({dataset.controls} controls); update {config.update}, "
        f"init cross-cov {config.init_cross_cov}; {sigmas}"
    )


def estimates_table(engine: EkfSlam) -> str:
    """The final landmark estimates, one row each."""
    rows = ["landmark   estimate x   estimate y"]
    rows += [
        f"L{j:<8d} {x:11.4f}  {y:11.4f}" for j, (x, y) in zip(engine.landmark_ids, engine.landmark_means())
    ]
    return "\n".join(rows)


def errors_table(errors: LandmarkErrors) -> str:
    """Per landmark: estimate, truth, Euclidean and Mahalanobis distance; then their means."""
    rows = [
        "landmark   estimate (x, y)       truth (x, y)          euclidean  mahalanobis",
    ]
    for j, est, true, e, m in zip(
        errors.ids, errors.estimates, errors.truth, errors.euclidean, errors.mahalanobis
    ):
        rows.append(f"L{j:<8d} {_pair(est)}  {_pair(true)}  {e:9.4f}  {m:11.4f}")
    rows.append(
        f"{'mean':<54s}{errors.mean_euclidean:9.4f}  {errors.mean_mahalanobis:11.4f}"
    )
    return "\n".join(rows)


def covariance_text(P: Matrix) -> str:
    """P with 4 decimals, one row per line."""
    return np.array2string(
        np.asarray(P), precision=4, suppress_small=True, max_line_width=10_000, threshold=10**9,
        floatmode="fixed",
    )


def _pair(point: np.ndarray) -> str:
    return f"({point[0]:8.4f}, {point[1]:8.4f})"
