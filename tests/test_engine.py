"""The block engine against docs/model.md: hand-derived numbers, dense formulas, invariants."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import BUNDLED_DATA
from dense_ekf import dense_predict, dense_update

from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.models.course import Sigmas, measure
from slamviz.core.records import Control, Measurement
from slamviz.core.run import run_steps
from slamviz.dataset import parse_course
from slamviz.errors import SlamvizError


def measurement(z, ids=None, line=1) -> Measurement:
    z = np.asarray(z, dtype=np.float64).reshape(-1, 2)
    return Measurement(tuple(range(len(z))) if ids is None else tuple(ids), z, line)


def random_engine(rng, k=5, update="batch", cross="exact") -> EkfSlam:
    """An engine with k landmarks, a few steps in, so P has rich correlations."""
    engine = EkfSlam(FilterConfig(update=update, init_cross_cov=cross))
    landmarks = rng.uniform(-8, 8, size=(k, 2)) + [10, 0]
    engine.initialise(measurement([measure(engine.x[:3], l) for l in landmarks]))
    for _ in range(3):
        engine.predict(Control(1.0, 0.2, 2))
        z = [measure(engine.x[:3], l) + rng.normal(scale=[0.01, 0.05]) for l in landmarks]
        engine.update(measurement(z))
    return engine


ALL_MODES = [(u, c) for u in ("sequential", "batch") for c in ("zero", "exact")]


def test_one_landmark_by_hand():
    # Derived on paper for pose 0, P_pose = diag(a, a, c), one landmark seen at beta = 0, r = 2.
    a = c = 0.01
    q_beta, q_r = 0.01**2, 0.1**2
    config = FilterConfig(
        sigmas=Sigmas(sigma_x=0.1, sigma_y=0.1, sigma_alpha=0.1, sigma_beta=0.01, sigma_r=0.1),
        initial_pose_sigmas=(0.1, 0.1, 0.1),
    )
    engine = EkfSlam(config)
    engine.initialise(measurement([0.0, 2.0]))
    # l = (2, 0); L_p = [[1,0,0],[0,1,2]], L_z = [[0,1],[2,0]]:
    # P_ll = diag(a + q_r, a + 4c + 4 q_beta), cross terms zero.
    np.testing.assert_allclose(engine.x, [0, 0, 0, 2, 0], atol=1e-15)
    np.testing.assert_allclose(
        engine.P[3:, 3:], np.diag([a + q_r, a + 4 * c + 4 * q_beta]), atol=1e-15
    )
    # Predict d = 1: G = [[1,0,0],[0,1,1],[0,0,1]], R_world = R at theta = 0.
    engine.predict(Control(1.0, 0.0, 2))
    P_pose = np.array([[a + 0.01, 0, 0], [0, a + c + 0.01, c], [0, c, c + 0.01]])
    np.testing.assert_allclose(engine.x[:3], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(engine.P[:3, :3], P_pose, atol=1e-15)
    # Update with z = (0, 1.1): dx = 1, dy = 0, so H_bearing = [0,-1,-1 | 0,1], H_range =
    # [-1,0,0 | 1,0]; the two rows touch disjoint uncorrelated entries and S is diagonal.
    # Range: S_r = P_xx + P_lx + q_r = 0.02 + 0.02 + 0.01 = 0.05, nu_r = 0.1
    #   x_r' = 1 - P_xx / S_r * nu_r = 0.96, l_x' = 2 + P_lx / S_r * nu_r = 2.04,
    #   P_xx' = P_xx - P_xx^2 / S_r = 0.012.
    # Bearing: nu_b = 0 so y, theta, l_y stay; S_b = 0.03 + 2*0.01 + 0.02 + 0.0504 + 0.0001.
    step = engine.update(measurement([0.0, 1.1], line=3))
    np.testing.assert_allclose(engine.x, [0.96, 0, 0, 2.04, 0], atol=1e-12)
    assert engine.P[0, 0] == pytest.approx(0.012, abs=1e-12)
    (inn,) = step.innovations
    np.testing.assert_allclose(inn.S, np.diag([0.1205, 0.05]), atol=1e-12)
    assert inn.nis == pytest.approx(0.1**2 / 0.05, abs=1e-12)
    assert step.nis == pytest.approx(0.2, abs=1e-12) and step.dof == 2


@pytest.mark.parametrize("update, cross", ALL_MODES)
def test_engine_matches_dense_textbook_formulas(update, cross):
    rng = np.random.default_rng(3)
    engine = random_engine(rng, update=update, cross=cross)
    sigmas = engine.config.sigmas
    x, P = engine.x.copy(), engine.P.copy()
    engine.predict(Control(2.0, -0.4, 9))
    x, P = dense_predict(x, P, 2.0, -0.4, sigmas.R)
    np.testing.assert_allclose(engine.x, x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(engine.P, P, rtol=1e-9, atol=1e-12)
    landmarks = engine.landmark_means().copy()
    z = [measure(engine.x[:3], l) + rng.normal(scale=[0.02, 0.1]) for l in landmarks]
    engine.update(measurement(z, line=10))
    slots = [engine.slot(j) for j in engine.landmark_ids]
    if update == "batch":
        x, P = dense_update(x, P, slots, z, sigmas.Q)
    else:
        for s, z_j in zip(slots, z):
            x, P = dense_update(x, P, [s], [z_j], sigmas.Q)
    np.testing.assert_allclose(engine.x, x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(engine.P, P, rtol=1e-9, atol=1e-12)


def test_exact_initial_cross_covariance_is_first_order():
    # With pose covariance P0, the exact cross terms are L_p P0 and L_p,i P0 L_p,j^T.
    engine = EkfSlam(FilterConfig(init_cross_cov="exact", initial_pose=(1.0, 2.0, 0.5)))
    pose = engine.x.copy()
    P0 = engine.P.copy()
    z = np.array([[0.3, 4.0], [-1.0, 2.5]])
    engine.initialise(measurement(z))
    from slamviz.core.models.course import inverse_measure_jacobians

    L0, _ = inverse_measure_jacobians(pose, z[0])
    L1, _ = inverse_measure_jacobians(pose, z[1])
    np.testing.assert_allclose(engine.P[3:5, :3], L0 @ P0, atol=1e-15)
    np.testing.assert_allclose(engine.P[5:7, :3], L1 @ P0, atol=1e-15)
    np.testing.assert_allclose(engine.P[3:5, 5:7], L0 @ P0 @ L1.T, atol=1e-15)
    zero = EkfSlam(FilterConfig(init_cross_cov="zero", initial_pose=(1.0, 2.0, 0.5)))
    zero.initialise(measurement(z))
    assert not zero.P[3:, :3].any() and not zero.P[3:5, 5:7].any()
    np.testing.assert_array_equal(np.diagonal(zero.P), np.diagonal(engine.P))


@pytest.mark.parametrize("update, cross", ALL_MODES)
def test_predict_touches_only_pose_rows_and_columns(update, cross):
    engine = random_engine(np.random.default_rng(1), update=update, cross=cross)
    x_before, P_before = engine.x.copy(), engine.P.copy()
    engine.predict(Control(3.0, 1.0, 5))
    np.testing.assert_array_equal(engine.P[3:, 3:], P_before[3:, 3:])
    np.testing.assert_array_equal(engine.x[3:], x_before[3:])
    assert not np.array_equal(engine.P[:3, 3:], P_before[:3, 3:])


@pytest.mark.parametrize("update, cross", ALL_MODES)
def test_P_stays_symmetric_and_psd_through_the_bundled_run(update, cross):
    engine = EkfSlam(FilterConfig(update=update, init_cross_cov=cross))
    for step in run_steps(engine, parse_course(BUNDLED_DATA)):
        P = engine.P  # exactly symmetric by construction; see the test on the stored triangle
        eigenvalues = np.linalg.eigvalsh(P)
        assert eigenvalues.min() >= -1e-12 * eigenvalues.max(), f"line {step.record.line}"


def test_sequential_and_batch_agree_to_first_order():
    """With innovations of size eps the two modes differ by O(eps^2) in the mean."""
    base = random_engine(np.random.default_rng(5), k=4, update="batch")
    landmarks = base.landmark_means().copy()
    z_hat = np.array([measure(base.x[:3], l) for l in landmarks])
    direction = np.random.default_rng(6).normal(size=z_hat.shape)

    def difference(eps):
        states = []
        for update in ("sequential", "batch"):
            engine = EkfSlam(dataclasses.replace(base.config, update=update))
            engine._x, engine._P = base.x.copy(), base.P.copy()
            engine._slot = dict(base._slot)
            engine.update(measurement(z_hat + eps * direction))
            states.append((engine.x.copy(), engine.P.copy()))
        (xs, Ps), (xb, Pb) = states
        return np.abs(xs - xb).max(), np.abs(Ps - Pb).max()

    dx0, dP0 = difference(0.0)
    assert dx0 < 1e-12 and dP0 < 1e-12  # zero innovation: a linear problem, identical answers
    dx1, _ = difference(1e-2)
    dx2, _ = difference(5e-3)
    assert dx1 > 0
    assert 3.0 < dx1 / dx2 < 5.0  # halving eps quarters the difference: second order


def test_single_landmark_update_is_the_same_in_both_modes():
    noise = np.random.default_rng(11).normal(scale=0.05, size=2)
    results = []
    for update in ("sequential", "batch"):
        engine = EkfSlam(FilterConfig(update=update))
        engine.initialise(measurement([0.5, 4.0]))
        engine.predict(Control(1.0, 0.1, 2))
        engine.update(measurement(measure(engine.x[:3], engine.x[3:5]) + noise))
        results.append((engine.x.copy(), engine.P.copy()))
    np.testing.assert_allclose(results[0][0], results[1][0], atol=1e-15)
    np.testing.assert_allclose(results[0][1], results[1][1], atol=1e-15)


def test_update_wraps_the_bearing_innovation_at_pi():
    # A landmark straight behind the robot: predicted bearing -pi, measured just below +pi.
    engine = EkfSlam()
    engine.initialise(measurement([np.pi - 1e-9, 5.0, 0.5, 3.0]))
    step = engine.update(measurement([np.pi - 0.004, 5.0, 0.5, 3.0], line=2))
    nu_bearing = step.innovations[0].nu[0]
    assert nu_bearing == pytest.approx(-0.004 + 1e-9, abs=1e-9)
    assert abs(engine.x[2]) < 0.01  # an unwrapped 2*pi innovation would throw theta far away


def test_step_results_and_views_are_read_only():
    engine = EkfSlam()
    step = engine.initialise(measurement([0.2, 3.0, 1.0, 4.0]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        step.landmarks = ()
    with pytest.raises(ValueError):
        step.pose.cov[0, 0] = 1.0
    with pytest.raises(ValueError):
        engine.P[0, 0] = 1.0
    with pytest.raises(ValueError):
        engine.x[0] = 1.0
    assert step.landmarks == (0, 1)


@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_a_landmark_seen_late_is_added_after_the_correction_with_exact_cross_terms(update):
    from slamviz.core.models.course import inverse_measure, inverse_measure_jacobians

    rng = np.random.default_rng(8)
    engine = random_engine(rng, k=3, update=update, cross="zero")
    engine.predict(Control(1.0, 0.3, 20))
    known = [measure(engine.x[:3], l) + rng.normal(scale=[0.01, 0.05]) for l in engine.landmark_means()]
    z_new = np.array([0.7, 4.0])
    # The same correction without the new landmark, for reference.
    reference = EkfSlam(engine.config)
    reference._x, reference._P, reference._slot = engine.x.copy(), engine.P.copy(), dict(engine._slot)
    reference.update(measurement(known, ids=[0, 1, 2], line=21))
    step = engine.update(measurement([*known, z_new], ids=[0, 1, 2, 7], line=21))
    assert step.initialised == (7,) and [i.landmark for i in step.innovations] == [0, 1, 2]
    assert step.dof == 6 and engine.landmark_ids == (0, 1, 2, 7)
    n = len(reference.x)
    np.testing.assert_array_equal(engine.x[:n], reference.x)
    np.testing.assert_array_equal(engine.P[:n, :n], reference.P)
    pose, P = reference.x[:3], reference.P
    L_pose, L_z = inverse_measure_jacobians(pose, z_new)
    np.testing.assert_allclose(engine.x[n:], inverse_measure(pose, z_new), atol=1e-15)
    np.testing.assert_allclose(engine.P[n:, :n], L_pose @ P[:3, :], atol=1e-15)
    np.testing.assert_allclose(
        engine.P[n:, n:], L_pose @ P[:3, :3] @ L_pose.T + L_z @ engine.config.sigmas.Q @ L_z.T, atol=1e-15
    )


def test_partial_observations_match_the_dense_formulas():
    rng = np.random.default_rng(12)
    engine = random_engine(rng, k=6, update="batch")
    x, P = engine.x.copy(), engine.P.copy()
    subset = [4, 1, 5]
    z = [measure(x[:3], x[engine.slot(j) : engine.slot(j) + 2]) + rng.normal(scale=[0.01, 0.05]) for j in subset]
    engine.update(measurement(z, ids=subset, line=30))
    x, P = dense_update(x, P, [engine.slot(j) for j in subset], z, engine.config.sigmas.Q)
    np.testing.assert_allclose(engine.x, x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(engine.P, P, rtol=1e-9, atol=1e-12)


def test_a_measurement_that_sees_nothing_changes_nothing():
    engine = random_engine(np.random.default_rng(2), k=2)
    x, P = engine.x.copy(), engine.P.copy()
    step = engine.update(measurement(np.empty((0, 2)), ids=[], line=40))
    assert step.dof == 0 and step.innovations == () and step.initialised == ()
    np.testing.assert_array_equal(engine.x, x)
    np.testing.assert_array_equal(engine.P, P)


@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_the_in_place_syrk_path_matches_the_dense_formulas_at_scale(update):
    """From SCALE_FROM states on the downdate is BLAS syrk on the lower triangle only."""
    from slamviz.core.filters.lower import SCALE_FROM

    rng = np.random.default_rng(31)
    k = (SCALE_FROM - 3) // 2 + 10
    engine = random_engine(rng, k=k, update=update)
    assert len(engine.x) >= SCALE_FROM
    for step in range(3):
        x, P = engine.x.copy(), engine.P.copy()
        engine.predict(Control(1.5, 0.2, 50 + step))
        x, P = dense_predict(x, P, 1.5, 0.2, engine.config.sigmas.R)
        subset = [int(j) for j in rng.choice(k, size=20, replace=False)]
        z = [measure(x[:3], x[engine.slot(j) : engine.slot(j) + 2]) + rng.normal(scale=[0.01, 0.05]) for j in subset]
        engine.update(measurement(z, ids=subset, line=60 + step))
        slots = [engine.slot(j) for j in subset]
        if update == "batch":
            x, P = dense_update(x, P, slots, z, engine.config.sigmas.Q)
        else:
            for s, z_j in zip(slots, z):
                x, P = dense_update(x, P, [s], [z_j], engine.config.sigmas.Q)
        scale = np.abs(P).max()
        np.testing.assert_allclose(engine.x, x, rtol=1e-9, atol=1e-12)
        assert np.abs(engine.P - P).max() <= 1e-9 * scale


@pytest.mark.parametrize("k", [4, 110])  # the numpy path and the in-place syrk path
@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_no_operation_reads_the_stale_upper_triangle(k, update):
    """Only the stored lower triangle is kept current: poisoning the strict upper triangle with
    NaN must change nothing a filter step computes (a read of it would spread the NaN)."""
    rng = np.random.default_rng(k)
    clean = random_engine(rng, k=k, update=update)
    poisoned = EkfSlam(clean.config)
    poisoned._x, poisoned._slot = clean.x.copy(), dict(clean._slot)
    poisoned._P = clean._P.copy()
    poisoned._P[np.triu_indices(len(clean.x), 1)] = np.nan
    ids = [int(j) for j in rng.choice(k, size=min(k, 20), replace=False)]
    z = [measure(clean.x[:3], clean.x[clean.slot(j) : clean.slot(j) + 2]) + rng.normal(scale=[0.01, 0.05]) for j in ids]
    new = np.array([0.3, 3.0])
    for engine in (clean, poisoned):
        engine.predict(Control(1.0, 0.1, 70))
        engine.update(measurement([*z, new], ids=[*ids, 10_000], line=71))
    np.testing.assert_array_equal(poisoned.x, clean.x)
    np.testing.assert_array_equal(poisoned.P, clean.P)
    np.testing.assert_array_equal(poisoned.landmark_covariances(), clean.landmark_covariances())


@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_each_innovation_carries_its_landmarks_block_just_before_its_correction(update):
    """Sequential: landmark 3's prior block is the one after landmark 1's correction; batch: both
    are the blocks before the one joint correction."""
    engine = random_engine(np.random.default_rng(6), k=4, update=update)
    before = {j: engine.P[engine.slot(j) : engine.slot(j) + 2, engine.slot(j) : engine.slot(j) + 2].copy() for j in (1, 3)}
    z = [measure(engine.x[:3], engine.landmark_means()[j]) + [0.01, -0.05] for j in (1, 3)]
    after_first = EkfSlam(engine.config)
    after_first._x, after_first._P, after_first._slot = engine.x.copy(), engine.P.copy(), dict(engine._slot)
    after_first.update(measurement(z[:1], ids=[1], line=9))
    first, second = engine.update(measurement(z, ids=[1, 3], line=9)).innovations
    np.testing.assert_array_equal(first.landmark_cov_prior, before[1])
    s = engine.slot(3)
    expected = after_first.P[s : s + 2, s : s + 2] if update == "sequential" else before[3]
    np.testing.assert_allclose(second.landmark_cov_prior, expected, rtol=1e-12)
    assert np.trace(second.landmark_cov) < np.trace(second.landmark_cov_prior)


def test_the_symmetric_P_is_built_from_the_lower_triangle_alone_tile_by_tile():
    from slamviz.core.filters.lower import TILE, from_lower

    n = 2 * TILE + 37  # three tile rows, the last one partial
    lower = np.tril(np.random.default_rng(3).normal(size=(n, n)))
    stored = lower + np.triu(np.full((n, n), np.nan), 1)  # the strict upper triangle is never read
    expected = lower + np.tril(lower, -1).T
    np.testing.assert_array_equal(from_lower(stored), expected)
    as32 = from_lower(stored, np.float32)  # the heatmaps' copy, in one pass
    assert as32.dtype == np.float32 and np.array_equal(as32, expected.astype(np.float32))


def test_a_map_beyond_this_machines_memory_is_refused_before_p_is_allocated():
    k = 100_000  # P of 200003 rows: 298 GiB, 596 with the copy
    engine = EkfSlam(FilterConfig())
    with pytest.raises(SlamvizError, match=f"{k} new landmarks would make P 200003 x 200003, 596.1 GiB with the copy"):
        engine.initialise(measurement(np.tile([0.1, 5.0], (k, 1)), ids=tuple(range(k))))
    assert len(engine.landmark_ids) == 0
