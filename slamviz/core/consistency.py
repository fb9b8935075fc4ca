"""Filter consistency: pose NEES against the true pose, NIS bands, and their Monte Carlo averages.

NEES = e^T P_pose^-1 e with e = estimate - truth (heading wrapped) is chi-square with 3 dof for a
consistent filter; NIS = nu^T S^-1 nu with 2m dof for m landmarks. Averaged over N independent
runs, N * mean is chi-square with N dof (Bar-Shalom, Li, Kirubarajan, ch. 5.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slamviz.core.numerics import Matrix, Vector, wrap
from slamviz.core.stats import band
from slamviz.core.steps import PoseBelief

POSE_DOF = 3


def pose_error(belief: PoseBelief, true_pose: Vector) -> Vector:
    """e = estimate - truth, heading wrapped."""
    e = np.asarray(belief.mean, dtype=np.float64) - true_pose
    e[2] = wrap(e[2])
    return e


def pose_nees(belief: PoseBelief, true_pose: Vector) -> float:
    """e^T P_pose^-1 e."""
    e = pose_error(belief, true_pose)
    return float(e @ np.linalg.solve(belief.cov, e))


@dataclass(frozen=True, eq=False)
class Averaged:
    """A statistic averaged over runs per step: mean (steps,), its dof per run (steps,) and the
    95% band of that mean (steps, 2); NaN where no run has a value."""

    mean: Vector
    dof: np.ndarray
    bands: Matrix

    def band_summary(self) -> list[float] | list[list[float] | None]:
        """[lo, hi] where every step with a value shares one band, else one per step (None where none)."""
        known = ~np.isnan(self.bands[:, 0])
        rows = {tuple(row) for row in self.bands[known].tolist()}
        if len(rows) == 1:
            return list(rows.pop())
        return [row if k else None for row, k in zip(self.bands.tolist(), known)]

    def fraction_in_band(self) -> float:
        known = ~np.isnan(self.mean)
        inside = (self.mean >= self.bands[:, 0]) & (self.mean <= self.bands[:, 1])
        return float(inside[known].mean()) if known.any() else float("nan")


def average(values: Matrix, dofs: np.ndarray) -> Averaged:
    """Average (runs, steps) chi-square values whose dof (runs, steps) may differ between runs
    (0 where a run has no value, NaN there): the sum over runs is chi-square with the summed dof,
    which gives each step's band of the mean."""
    values = np.asarray(values, dtype=np.float64)
    runs = values.shape[0]
    total_dof = np.asarray(dofs).sum(axis=0)
    known = total_dof > 0
    mean = np.where(known, np.nansum(values, axis=0) / runs, np.nan)
    bands = np.full((values.shape[1], 2), np.nan)
    for step in np.flatnonzero(known):
        bands[step] = np.array(band(int(total_dof[step]), 1)) / runs
    return Averaged(mean, total_dof / runs, bands)


def dof_summary(averaged: Averaged) -> float | list[float]:
    """The dof per run: one number where every step has the same, else the list per step."""
    known = averaged.dof[~np.isnan(averaged.mean)]
    if len(set(known.tolist())) == 1:
        return int(known[0]) if float(known[0]).is_integer() else float(known[0])
    return averaged.dof.tolist()
