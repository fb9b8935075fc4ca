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


@pytest.mark.parametrize("dof", [1, 2, 3, 4, 7, 20])
def test_log_survival_matches_scipy_far_into_the_tail(dof):
    """ln P(X > x), the NIS's map to 2 dof where the dof vary: in log space, so a NIS of 3000
    (a survival of 1e-650) is still a number; infinite x is -inf and NaN stays NaN."""
    import math

    from scipy.stats import chi2

    from slamviz.core.stats import chi2_log_survival

    for x in (1e-6, 0.3, 2.0, 11.0, 60.0, 400.0):
        assert chi2_log_survival(x, dof) == pytest.approx(chi2.logsf(x, dof), rel=1e-8, abs=1e-12)
    # Past scipy's underflow (it gives -inf at 3000): ln Q = ln Gamma(s, h) - ln Gamma(s), s = dof/2,
    # h = x/2, with Gamma(s, h) ~ h^(s-1) e^-h (1 + (s-1)/h + (s-1)(s-2)/h^2), the incomplete gamma's
    # asymptotic series.
    s, h = dof / 2, 1500.0
    series = (s - 1) * math.log(h) - h + math.log1p((s - 1) / h + (s - 1) * (s - 2) / h**2) - math.lgamma(s)
    assert chi2_log_survival(2 * h, dof) == pytest.approx(series, rel=1e-9)
    assert chi2_log_survival(0.0, dof) == 0.0 and chi2_log_survival(math.inf, dof) == -math.inf
    assert math.isnan(chi2_log_survival(math.nan, dof))
    assert chi2_log_survival(5e-324, dof) == 0.0  # the smallest float: x/2 underflows to 0


@pytest.mark.parametrize("dof", [1, 3, 5])
@pytest.mark.parametrize("x", [1400.0, 1420.0, 1450.0, 1480.0, 1500.0])
def test_log_survival_of_odd_dof_holds_where_erfc_is_subnormal(dof, x):
    """Between x = 1405 and 1482, erfc(sqrt(x/2)) is a subnormal float with few bits left: the
    asymptotic series takes over before it (the incomplete gamma's series, four terms, as reference)."""
    import math

    from slamviz.core.stats import chi2_log_survival

    s, h = dof / 2, x / 2
    terms = [1.0, s - 1, (s - 1) * (s - 2), (s - 1) * (s - 2) * (s - 3)]
    series = (s - 1) * math.log(h) - h + math.log(sum(t / h**k for k, t in enumerate(terms))) - math.lgamma(s)
    assert chi2_log_survival(x, dof) == pytest.approx(series, rel=1e-10)
