"""The Joseph-form variant (``--form joseph``, core/filters/joseph.py): for a gain that is not
the optimal one, against the textbook formula written densely; with the engine's own gain,
against the short form it then equals; and from the command line. test_registries runs it through every form's invariants."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import BUNDLED_DATA, slamviz
from dense_ekf import dense_linearisation
from test_engine import measurement

from slamviz.core.filters import EkfSlam, FilterConfig, filter_for
from slamviz.core.filters.joseph import JosephEkf
from slamviz.core.models.course import Sigmas, measure
from slamviz.core.records import Control
from slamviz.core.run import run_steps
from slamviz.dataset import parse_course


def test_with_any_gain_p_is_the_textbook_joseph_update():
    """The two forms differ only for a gain that is not P H^T S^-1: here one made from 2 P (a
    filter that thinks itself twice as uncertain). Joseph's P is then the estimate's true
    covariance, (I - K H) P (I - K H)^T + K Q K^T; the short form's is not."""
    rng = np.random.default_rng(3)
    engines = [cls(FilterConfig(update="batch")) for cls in (JosephEkf, EkfSlam)]
    landmarks = rng.uniform(-8, 8, size=(4, 2)) + [10, 0]
    z = np.array([measure(np.zeros(3), l) for l in landmarks])
    for engine in engines:
        engine.initialise(measurement(z))
        engine.predict(Control(1.0, 0.2, 2))
    x, P = engines[0].x.copy(), engines[0].P.copy()
    slots, Q = [engines[0].slot(j) for j in engines[0].landmark_ids], Sigmas().Q
    H, _ = dense_linearisation(x, slots, z)
    S_wrong = H @ (2 * P) @ H.T + np.kron(np.eye(4), Q)
    K = 2 * P @ H.T @ np.linalg.inv(S_wrong)
    L = np.linalg.cholesky(S_wrong)
    I_KH = np.eye(len(x)) - K @ H
    expected = I_KH @ P @ I_KH.T + K @ np.kron(np.eye(4), Q) @ K.T
    afters = []
    for engine in engines:
        lin = engine.linearise([(j, z_j, Q) for j, z_j in zip(engine.landmark_ids, z)])
        engine.update_covariance(lin.corrected(S_wrong, L, np.linalg.solve(L, H @ (2 * P)), np.zeros(8)))
        afters.append(engine.P)
    np.testing.assert_allclose(afters[0], expected, rtol=1e-9, atol=1e-12)
    assert np.abs(afters[1] - expected).max() > 1e-3  # the short form is right for the optimal gain only


@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_the_bundled_run_equals_the_short_form(update):
    data = parse_course(BUNDLED_DATA)
    ends = []
    for form in ("full", "joseph"):
        engine = filter_for(data, FilterConfig(form=form, update=update))
        for _ in run_steps(engine, data):
            pass
        ends.append((engine.x.copy(), engine.P.copy()))
    (x_short, P_short), (x_joseph, P_joseph) = ends
    np.testing.assert_allclose(x_joseph, x_short, atol=1e-10)
    np.testing.assert_allclose(P_joseph, P_short, atol=1e-12)


def test_form_joseph_builds_the_joseph_variant_behind_its_layers():
    from slamviz.core.filters import Forgetting, capability

    config = FilterConfig(form="joseph", forgetting=Forgetting(beyond=10.0))
    engine = filter_for(parse_course(BUNDLED_DATA), config)
    assert capability(engine, JosephEkf) is not None and not isinstance(filter_for(parse_course(BUNDLED_DATA)), JosephEkf)


def test_a_covariance_of_another_shape_is_refused():
    engine = JosephEkf()
    with pytest.raises(ValueError, match=r"a covariance of shape \(4, 4\) for a state of 3 entries"):
        engine.set_covariance(np.eye(4))


def test_eval_with_form_joseph_prints_the_full_forms_table():
    tables = [slamviz("eval", str(BUNDLED_DATA), "--form", form) for form in ("full", "joseph")]
    assert all(done.returncode == 0 for done in tables), [done.stderr for done in tables]
    assert tables[1].stdout == tables[0].stdout
