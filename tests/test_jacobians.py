"""Where the Jacobians are evaluated (``filters.jacobians``, ALGORITHMS.md "Consistent EKF-SLAM"):
the observability matrix's rank (N - 3 with first estimates, the constraint or the truth; N - 2
for the plain EKF), the projection against an independent null-space basis, FEJ equal to the
plain EKF where both use the same points, and the options' refusals."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from conftest import BUNDLED_DATA

from slamviz.core.errors import SlamvizError
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.jacobians import JACOBIANS, constrained, jacobians_for, unobservable_basis
from slamviz.core.models.sigmas import Sigmas
from slamviz.core.records import Measurement
from slamviz.dataset import load
from slamviz.dataset.simulate import Scenario, Sensor

PRIOR = (0.02, 0.02, 0.02)
WORLD = Scenario("loop", landmarks=5, steps=14, start_sigmas=PRIOR, seed=8)


def observability_matrix(dataset, config) -> np.ndarray:
    """[H_0; H_1 Phi_0; H_2 Phi_1 Phi_0; ...] over the whole run, from the Phi and H the engine
    used (every landmark in the state from the first line, so N stays fixed)."""
    engine = filter_for(dataset, config)
    n = 3 + 2 * dataset.k
    product, rows = np.eye(n), []
    motion = engine.jacobians.motion

    def spy(G, before, after):
        Phi = np.eye(n)
        Phi[:3, :3] = motion(G, before, after)
        nonlocal product
        product = Phi @ product
        return Phi[:3, :3]

    def corrected(lin):
        H = np.zeros((lin.dim * len(lin.ids), n))
        for i, s in enumerate(lin.starts):
            H[i * lin.dim : (i + 1) * lin.dim, :3] = lin.H_pose[i]
            H[i * lin.dim : (i + 1) * lin.dim, s : s + 2] = lin.H_landmark[i]
        rows.append(H @ product)

    engine.jacobians.motion = spy
    engine.initialise(dataset.first)
    assert len(engine.landmark_ids) == dataset.k
    for record in dataset.records:
        engine.update(record, corrected) if isinstance(record, Measurement) else engine.predict(record)
    return np.concatenate(rows)


@pytest.mark.parametrize("update", ["sequential", "batch"])
@pytest.mark.parametrize("jacobians", JACOBIANS)
def test_the_observability_matrix_keeps_three_unobservable_directions_unless_linearised_at_the_latest_estimate(jacobians, update):
    dataset = WORLD.run(0).dataset()
    config = FilterConfig(initial_pose_sigmas=PRIOR, init_cross_cov="exact", update=update, jacobians=jacobians)
    s = np.linalg.svd(observability_matrix(dataset, config), compute_uv=False)
    n = 3 + 2 * dataset.k
    relative = s / s[0]
    assert relative[n - 4] > 1e-6  # N - 3 directions observed by every choice
    if jacobians == "current":
        assert relative[n - 3] > 1e-6 > relative[n - 2]  # rank N - 2: the heading looks observable
    else:
        assert relative[n - 3] < 1e-12  # rank N - 3: x, y and heading unobservable, as in truth


def worst_blindness(dataset, config) -> float:
    """max |H N| / |H| over every correction, N the unobservable basis propagated with the
    filter's own Jacobians: through each predict (N_pose <- Phi N_pose) and into each landmark
    placed (N_l = L_p N_pose), from N at the initial pose."""
    engine = filter_for(dataset, config)
    x0, y0 = config.initial_pose[:2]
    N = {"pose": np.array([[1.0, 0.0, -y0], [0.0, 1.0, x0], [0.0, 0.0, 1.0]])}
    motion, placing, worst = engine.jacobians.motion, engine.jacobians.placing, [0.0]

    def spy_motion(G, before, after):
        Phi = motion(G, before, after)
        N["pose"] = Phi @ N["pose"]
        return Phi

    def spy_placing(placements):
        placements = placing(placements)
        for p in placements:
            N[p.landmark] = p.L_pose @ N["pose"]
        return placements

    def corrected(lin):
        for i, j in enumerate(lin.ids):
            H = np.concatenate([lin.H_pose[i], lin.H_landmark[i]], axis=1)
            HN = H @ np.concatenate([N["pose"], N[j]])
            worst[0] = max(worst[0], np.abs(HN).max() / np.abs(H).max())

    engine.jacobians.motion, engine.jacobians.placing = spy_motion, spy_placing
    engine.initialise(dataset.first)
    for record in dataset.records:
        engine.update(record, corrected) if isinstance(record, Measurement) else engine.predict(record)
    return worst[0]


@pytest.mark.parametrize("update", ["sequential", "batch"])
@pytest.mark.parametrize("jacobians", JACOBIANS)
def test_landmarks_placed_mid_run_keep_the_unobservable_directions_too(jacobians, update):
    """A sensor of 8 m: most landmarks enter after the first line. Their L_p is written at the
    choice's pose point, so H stays blind to N at every correction (found by an attack: L_p at the
    corrected pose broke it, |H N| / |H| up to 0.5)."""
    dataset = Scenario("loop", landmarks=12, steps=40, sensor=Sensor(8.0), start_sigmas=PRIOR, seed=3).run(0).dataset()
    assert len(dataset.first.landmark_ids) < 12
    worst = worst_blindness(dataset, FilterConfig(initial_pose_sigmas=PRIOR, init_cross_cov="exact", update=update,
                                                  jacobians=jacobians))
    assert worst > 1e-3 if jacobians == "current" else worst < 1e-9


def test_the_constrained_jacobian_is_the_nearest_one_blind_to_the_unobservable_directions():
    """H* = H Z Z^T with Z an orthonormal basis of N's orthogonal complement (scipy's null space of
    N^T): the Frobenius-nearest matrix with H* N = 0, derived independently of the closed form."""
    rng = np.random.default_rng(3)
    pose, landmarks = np.array([1.0, -2.0, 0.3]), rng.normal(size=(4, 2)) * 5
    H = rng.normal(size=(4, 2, 5))
    N = unobservable_basis(pose, landmarks)
    H_star = constrained(H, N)
    for i in range(4):
        Z = scipy.linalg.null_space(N[i].T)
        np.testing.assert_allclose(H_star[i], H[i] @ Z @ Z.T, atol=1e-12)
        np.testing.assert_allclose(H_star[i] @ N[i], 0.0, atol=1e-12)


def test_first_estimates_match_the_plain_ekf_where_both_linearise_at_the_same_points():
    """Initialise, one move, one batch update: the pose's first estimate is the prediction and each
    landmark's is its placement, so FEJ's Jacobians are the plain EKF's (to rounding: FEJ writes
    Phi with the positions at both ends of the move)."""
    dataset = WORLD.run(1).dataset()
    config = FilterConfig(initial_pose_sigmas=PRIOR, init_cross_cov="exact", update="batch")
    engines = [filter_for(dataset, dataclasses.replace(config, jacobians=j)) for j in ("current", "first-estimate")]
    for engine in engines:
        engine.initialise(dataset.first)
        engine.predict(dataset.records[0])
        engine.update(dataset.records[1])
    np.testing.assert_allclose(engines[1].x, engines[0].x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(engines[1].P, engines[0].P, rtol=0, atol=1e-12)
    engines[0].predict(dataset.records[2])
    engines[1].predict(dataset.records[2])
    engines[0].update(dataset.records[3])
    engines[1].update(dataset.records[3])
    assert np.abs(engines[1].P - engines[0].P).max() > 1e-9  # after a correction the points differ


def test_the_ideal_points_are_the_truth_seen_from_the_filters_initial_pose():
    """The true start lands on the filter's initial estimate; distances between true poses and
    landmarks are kept (a rigid move)."""
    sim = WORLD.run(2)
    dataset = sim.dataset()
    start = (1.0, -0.5, 0.7)
    ideal = jacobians_for("ideal", start, dataset)
    np.testing.assert_allclose(ideal.poses[0], start, atol=1e-12)
    moves = sum(not isinstance(r, Measurement) for r in dataset.records)
    assert len(ideal.poses) == moves + 1
    true_ends = sim.truth.poses[-1, :2] - sim.truth.landmarks[0]
    np.testing.assert_allclose(np.hypot(*(ideal.poses[-1, :2] - ideal.landmarks[0])), np.hypot(*true_ends), atol=1e-12)


def test_the_default_is_the_plain_ekf_unchanged():
    """``current`` hands the model's Jacobians through: the same numbers as an engine that never heard of the option."""
    data = load(BUNDLED_DATA)
    ours = filter_for(data, FilterConfig())
    plain = EkfSlam(FilterConfig(), ours.models)
    for engine in (ours, plain):
        engine.initialise(data.first)
        for record in data.records:
            engine.update(record) if isinstance(record, Measurement) else engine.predict(record)
    assert np.array_equal(ours.x, plain.x) and np.array_equal(ours.P, plain.P)
    assert ours.jacobians.name == "current"


def test_choices_that_cannot_apply_are_refused_in_one_line():
    with pytest.raises(SlamvizError, match="has no true trajectory") as caught:
        filter_for(load(BUNDLED_DATA), FilterConfig(jacobians="ideal"))
    assert "\n" not in str(caught.value)
    with pytest.raises(SlamvizError, match="FilterConfig.jacobians: expected one of 'current', .*, found 'sideways'"):
        FilterConfig(jacobians="sideways")  # refused where it is set, before any filter is made


def test_the_ideal_ekf_needs_the_datas_ids():
    dataset = WORLD.run(0).dataset()
    with pytest.raises(SlamvizError, match="needs the data.s ids: it can.t follow the filter.s own association \\(nn\\)"):
        filter_for(dataset, FilterConfig(jacobians="ideal", association=dataclasses.replace(FilterConfig().association, method="nn")))


def test_the_compressed_form_runs_the_ideal_ekf_as_the_full_one():
    from slamviz.core.filters import Region

    dataset = Scenario("loop", landmarks=30, steps=60, start_sigmas=PRIOR, seed=4).run(0).dataset()
    config = FilterConfig(initial_pose_sigmas=PRIOR, jacobians="ideal", region=Region(6.0, 2.0))
    full = filter_for(dataset, config)
    compressed = filter_for(dataset, dataclasses.replace(config, form="compressed"))
    for engine in (full, compressed):
        engine.initialise(dataset.first)
        for record in dataset.records:
            engine.update(record) if isinstance(record, Measurement) else engine.predict(record)
    compressed.settle()
    assert len(compressed.updates) >= 3
    np.testing.assert_allclose(compressed.x, full.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compressed.P, full.P, rtol=0, atol=1e-9)


def test_forgotten_landmarks_leave_the_first_estimates():
    dataset = WORLD.run(0).dataset()
    engine = filter_for(dataset, FilterConfig(jacobians="first-estimate", sigmas=Sigmas()))
    engine.initialise(dataset.first)
    engine.forget([0, 2])
    assert sorted(engine.jacobians.landmarks) == sorted(engine.landmark_ids) == [1, 3, 4]
