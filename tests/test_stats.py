"""The closed-form chi-square quantiles against scipy's."""

from __future__ import annotations

import pytest

from slamviz.core.stats import band, chi2_cdf, chi2_quantile

scipy_stats = pytest.importorskip("scipy.stats")


@pytest.mark.parametrize("dof", [1, 2, 3, 4, 5, 7, 12, 40, 150, 151, 1000])
@pytest.mark.parametrize("p", [0.001, 0.025, 0.5, 0.975, 0.999])
def test_quantile_matches_scipy(dof, p):
    assert chi2_quantile(p, dof) == pytest.approx(scipy_stats.chi2.ppf(p, dof), rel=1e-9)


@pytest.mark.parametrize("dof", [1, 2, 3, 6, 41])
def test_cdf_matches_scipy(dof):
    for x in (0.01, 0.5, dof, 3.0 * dof + 4):
        assert chi2_cdf(x, dof) == pytest.approx(scipy_stats.chi2.cdf(x, dof), abs=1e-12)


def test_the_n_run_band_of_3_dof():
    # The figure: 3 dof, 50 runs, two-sided 95%: about [2.36, 3.72].
    lo, hi = band(3, 50)
    assert lo == pytest.approx(2.36, abs=0.005) and hi == pytest.approx(3.72, abs=0.005)
