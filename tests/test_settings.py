"""The settings' constructors refuse what the command line refuses, naming the field and the value,
with a ``ConfigError``: a ``SlamvizError`` (the CLI prints it on one line) and a ``ValueError``."""

from __future__ import annotations

import math

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH

import slamviz
from slamviz.core.association import AssociationConfig
from slamviz.core.checks import is_count, is_open_probability, is_positive
from slamviz.core.filters import FilterConfig, Forgetting, Region
from slamviz.errors import ConfigError

REFUSED = [
    (lambda: slamviz.Sigmas(sigma_x=-1), "Sigmas.sigma_x: expected a finite number >= 0, found -1"),
    (lambda: slamviz.Sigmas(sigma_r=math.nan), "Sigmas.sigma_r: expected a finite number >= 0, found nan"),
    (lambda: slamviz.Sigmas(sigma_beta=math.inf), "Sigmas.sigma_beta: expected a finite number >= 0, found inf"),
    (lambda: slamviz.Sigmas(sigma_y="0.1"), "Sigmas.sigma_y: expected a finite number >= 0, found '0.1'"),
    (lambda: slamviz.Sigmas(sigma_y=True), "Sigmas.sigma_y: expected a finite number >= 0, found True"),
    (lambda: slamviz.Sigmas(sigma_alpha=10**400), "Sigmas.sigma_alpha: expected a finite number >= 0, found 1000"),
    (lambda: slamviz.Sigmas(sigma_x=1e-200), "Sigmas.sigma_x = 1e-200: its variance underflows to zero in double precision"),
    (lambda: slamviz.Sigmas(sigma_x=1e200), "Sigmas.sigma_x = 1e+200: its variance overflows in double precision"),
    (lambda: FilterConfig(update="bach"), "FilterConfig.update: expected one of 'sequential', 'batch', found 'bach'"),
    (lambda: FilterConfig(init_cross_cov="full"), "FilterConfig.init_cross_cov: expected one of 'zero', 'exact', found 'full'"),
    (lambda: FilterConfig(form="sparse"), "FilterConfig.form: expected one of 'full', 'compressed', 'joseph', found 'sparse'"),
    (lambda: FilterConfig(jacobians="fej"), "FilterConfig.jacobians: expected one of 'current', 'first-estimate', "),
    (lambda: FilterConfig(sigmas=(0.1, 0.1)), "FilterConfig.sigmas: expected a Sigmas, found (0.1, 0.1)"),
    (lambda: FilterConfig(initial_pose=(0, math.inf, 0)), "FilterConfig.initial_pose[1]: expected a finite number, found inf"),
    (lambda: FilterConfig(initial_pose_sigmas=(0.1, -0.1, 0.1)),
     "FilterConfig.initial_pose_sigmas[1]: expected a finite number >= 0, found -0.1"),
    (lambda: FilterConfig(initial_pose_sigmas=(0.1, 0.1)),
     "FilterConfig.initial_pose_sigmas: expected three numbers (x, y, theta), found (0.1, 0.1)"),
    (lambda: FilterConfig(initial_pose_sigmas=(1e-200, 1, 1)),
     "FilterConfig.initial_pose_sigmas[0] = 1e-200: its variance underflows to zero"),
    (lambda: AssociationConfig("nearest"), "AssociationConfig.method: expected one of 'auto', 'known', 'nn', 'jcbb', found 'nearest'"),
    (lambda: AssociationConfig(gate=1.0), "AssociationConfig.gate: expected a probability strictly between 0 and 1, found 1.0"),
    (lambda: AssociationConfig(new_landmark_gate=0), "AssociationConfig.new_landmark_gate: expected a probability strictly"),
    (lambda: AssociationConfig(gate=0.9, new_landmark_gate=0.5),
     "AssociationConfig.new_landmark_gate: expected at least the pairing gate (0.9), found 0.5"),
    (lambda: AssociationConfig(confirm=-1), "AssociationConfig.confirm: expected a whole number >= 0, found -1"),
    (lambda: AssociationConfig(confirm=1.5), "AssociationConfig.confirm: expected a whole number >= 0, found 1.5"),
    (lambda: AssociationConfig(budget=0), "AssociationConfig.budget: expected a whole number >= 1, found 0"),
    (lambda: Region(radius=-20.0), "Region.radius: expected a positive number (m), found -20.0"),
    (lambda: Region(leave=math.nan), "Region.leave: expected a positive number (m), found nan"),
    (lambda: Forgetting(beyond=0), "Forgetting.beyond: expected a positive number (m) or None, found 0"),
    (lambda: Forgetting(most=0), "Forgetting.most: expected a whole number >= 1 or None, found 0"),
]


@pytest.mark.parametrize("make, says", REFUSED, ids=[says.split(":")[0].split(" =")[0] + f"-{i}"
                                                     for i, (_, says) in enumerate(REFUSED)])
def test_a_setting_out_of_its_range_is_refused_naming_the_field_and_the_value(make, says):
    with pytest.raises(ConfigError) as caught:
        make()
    assert str(caught.value).startswith(says), str(caught.value)
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, slamviz.SlamvizError)


def test_a_sigma_of_zero_is_no_noise_and_allowed():
    """The simulator's noiseless world; the filter's R or Q may be zero too (the CLI asks for > 0)."""
    assert slamviz.Sigmas(0, 0, 0, 0, 0).R.sum() == 0
    assert FilterConfig(initial_pose_sigmas=(0, 0, 0)).initial_pose_sigmas == (0, 0, 0)


def test_the_settings_the_cli_takes_are_accepted():
    config = FilterConfig(sigmas=slamviz.Sigmas(1e-3, 2, 0.5, 1e-4, 10), initial_pose=(1, -2, 3.0),
                          initial_pose_sigmas=(1e-3, 1e-3, 1e-3), update="batch", init_cross_cov="exact",
                          association=AssociationConfig("jcbb", 0.95, 0.999, 0, 5), form="compressed",
                          region=Region(12.0, 5.0), forgetting=Forgetting(30.0, 100), jacobians="first-estimate")
    assert config.forgetting.active and config.at_scale


def test_a_refused_value_is_refused_before_anything_runs():
    data = slamviz.load(BUNDLED_DATA, truth=str(BUNDLED_TRUTH))
    with pytest.raises(ConfigError, match="record: ellipse_sigma: expected a positive number, found 0"):
        slamviz.record(data, ellipse_sigma=0)
    with pytest.raises(ConfigError, match="'sigma_q' is not a filter option"):
        slamviz.sweep(data, {"sigma_q": [1.0]})
    with pytest.raises(ConfigError, match="Sigmas.sigma_r: expected a finite number >= 0, found -0.1"):
        slamviz.sweep(data, {"sigma_r": [0.1, -0.1]})  # in this process, before any worker starts


@pytest.mark.parametrize("predicate, good, bad", [
    (is_positive, [1e-300, 1, 2.5, 10**300], [0, -1, math.inf, math.nan, 10**400, "1", None, True]),
    (is_open_probability, [1e-9, 0.5, 0.999999], [0, 1, 1.5, -0.1, math.nan, "0.5"]),
    (lambda v: is_count(v, 1), [1, 2, 10**400], [0, -1, 1.0, True, "1"]),
])
def test_the_shared_predicates(predicate, good, bad):
    """What the CLI's value types and the constructors can both test: one rule each."""
    assert all(predicate(v) for v in good) and not any(predicate(v) for v in bad)
