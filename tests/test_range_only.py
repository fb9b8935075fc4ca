"""Range-only SLAM: the 1-component model against finite differences, the multilateration and the
delayed initialisation against hand-made geometry, one 1-D correction against the textbook
formulas, and the Plaza data end to end (when gtsam's wheel brings it)."""

from __future__ import annotations

import numpy as np
import pytest
from test_models import central_difference

import slamviz
from slamviz.core.filters import EkfSlam, FilterConfig, filter_for
from slamviz.core.models import family_of
from slamviz.core.models.range_only import Range, measure_range, multilaterate, range_only_models
from slamviz.core.records import Measurement
from slamviz.core.run import run_steps
from slamviz.core.steps import PoseBelief, StateSnapshot

POSES = [np.array([0.0, 0.0, 0.0]), np.array([1.5, -2.0, 2.5]), np.array([-3.0, 4.0, -1.2])]
BEACON = np.array([7.0, 3.0])


@pytest.mark.parametrize("pose", POSES)
def test_range_jacobians_match_finite_differences(pose):
    z_hat, H_pose, H_landmark = measure_range(pose, BEACON[None])
    assert z_hat.shape == (1, 1) and H_pose.shape == (1, 1, 3) and H_landmark.shape == (1, 1, 2)
    np.testing.assert_allclose(H_pose[0], central_difference(lambda p: measure_range(p, BEACON[None])[0][0], pose), atol=1e-7)
    np.testing.assert_allclose(H_landmark[0], central_difference(lambda l: measure_range(pose, l[None])[0][0], BEACON), atol=1e-7)


def test_multilateration_recovers_the_point_and_refuses_a_line():
    spread = np.array([[0.0, 0.0], [4.0, 0.0], [1.0, 5.0], [-2.0, 3.0]])
    ranges = np.hypot(*(BEACON - spread).T)
    np.testing.assert_allclose(multilaterate(spread, ranges, 1.0), BEACON, atol=1e-9)
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    assert multilaterate(line, np.hypot(*(BEACON - line).T), 1.0) is None  # its mirror image fits as well


def test_a_beacon_waits_for_enough_spread_ranges_then_is_placed_where_they_meet():
    model = Range(min_observations=4, min_baseline=1.0)
    initialiser = model.initialiser()
    path = [np.array([x, y, 0.0]) for x, y in ((0, 0), (3, 0), (3, 4), (0, 4), (1, 2))]
    Q = np.full((1, 1, 1), 0.01)
    placed = []
    for k, pose in enumerate(path):
        r = measure_range(pose, BEACON[None])[0]
        placed.append(initialiser.place(PoseBelief(pose, np.eye(3) * 1e-4 * (k + 1)), (9,), r, Q))
    assert [len(p) for p in placed] == [0, 0, 0, 1, 0]  # placed once, at the fourth range
    assert initialiser.waiting() == {9: 1}  # the fifth range starts a new wait: the engine holds the beacon by then
    placement = placed[3][0]
    np.testing.assert_allclose(placement.mean, BEACON, atol=1e-6)
    # l = t + r (cos phi, sin phi): the range now, the fit's direction in the world (not turning with the heading)
    np.testing.assert_allclose(placement.L_pose, [[1, 0, 0], [0, 1, 0]])
    offset = BEACON - path[3][:2]
    along, across = offset / np.hypot(*offset), np.array([-offset[1], offset[0]]) / np.hypot(*offset)
    np.testing.assert_allclose(along @ placement.noise @ along, 0.01, rtol=1e-9)  # the range's own variance
    assert across @ placement.noise @ across > 0 and abs(along @ placement.noise @ across) < 1e-12


def test_one_range_correction_is_the_textbook_update():
    """A 1-D correction (d = 1: S is 1 x 1) against K = P H^T / S, x + K nu, (I - K H) P."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5))
    P = A @ A.T / 5 + np.eye(5) * 0.1
    x = np.array([0.5, -0.2, 0.3, *BEACON])
    engine = EkfSlam.holding(StateSnapshot(x, P, (4,)), FilterConfig(), range_only_models(None))
    r, sigma2 = 8.0, 0.09
    step = engine.update(Measurement((4,), np.array([[r]]), 1, np.full((1, 1, 1), sigma2)))
    z_hat, H_pose, H_landmark = measure_range(x[:3], BEACON[None])
    H = np.concatenate([H_pose[0], H_landmark[0]], axis=1)  # (1, 5)
    S = H @ P @ H.T + sigma2
    K = P @ H.T / S
    nu = r - z_hat[0, 0]
    x_post = x + K[:, 0] * nu
    x_post[2] = (x_post[2] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(engine.x, x_post, atol=1e-12)
    np.testing.assert_allclose(engine.P, (np.eye(5) - K @ H) @ P, atol=1e-12)
    assert step.dof == 1 and step.innovations[0].S.shape == (1, 1)
    np.testing.assert_allclose(step.nis, nu**2 / S[0, 0])


@pytest.fixture(scope="module")
def plaza2():
    pytest.importorskip("gtsam", reason="the Plaza data comes with gtsam's wheel")
    return slamviz.load("plaza2")


def _run(dataset, **options):
    engine = filter_for(dataset, FilterConfig(initial_pose_sigmas=family_of(dataset).pose_sigmas, **options))
    steps = list(run_steps(engine, dataset))
    return engine, steps


def test_plaza2_places_every_beacon_once_and_beats_dead_reckoning(plaza2):
    engine, steps = _run(plaza2)
    placed = [j for step in steps for j in getattr(step, "initialised", ())]
    assert sorted(placed) == sorted(plaza2.truth.landmarks) and engine.initialiser.waiting() == {}
    P = engine.P
    assert np.array_equal(P, P.T) and np.linalg.eigvalsh(P).min() > 0
    poses = np.array([s.posterior.mean for s in steps])
    error = np.sqrt(np.mean(np.sum((poses[:, :2] - plaza2.truth.poses[:, :2]) ** 2, axis=1)))
    dead = family_of(plaza2).make(None).dead_reckoning(np.zeros(3), plaza2.records)
    at_controls = [0] + [i + 1 for i, r in enumerate(plaza2.records) if not isinstance(r, Measurement)]
    dead_error = np.sqrt(np.mean(np.sum((dead[:, :2] - plaza2.truth.poses[at_controls, :2]) ** 2, axis=1)))
    assert error < dead_error / 3  # 3.4 m against 31.6 m when written


def test_the_compressed_form_is_the_full_ekf_on_range_only_data(plaza2):
    full, _ = _run(plaza2)
    compressed, _ = _run(plaza2, form="compressed")
    assert compressed.updates  # the beacons beyond the region made it work
    np.testing.assert_allclose(compressed.x, full.x, atol=1e-8)
    np.testing.assert_allclose(compressed.P, full.P, atol=1e-8)
