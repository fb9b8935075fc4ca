"""The Victoria Park model: relative-pose odometry and robot-frame points (slamviz.odometry),
each Jacobian against central finite differences, and the engine in these models against a
dense textbook EKF written independently (tests/dense_ekf.py)."""

from __future__ import annotations

import numpy as np
import pytest
from dense_ekf import dense_compose, dense_point_update
from test_models import central_difference

from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.models import Models
from slamviz.core.models import course as models
from slamviz.core.models import relative_pose as odometry
from slamviz.core.models.relative_pose import RelativePose, RobotFramePoint
from slamviz.core.records import Measurement, Odometry

POSES = [np.array([0.0, 0.0, 0.0]), np.array([1.5, -2.0, 2.5]), np.array([-3.0, 4.0, -1.2])]
DELTAS = [np.array([0.0, 0.0, 0.0]), np.array([0.8, -0.1, 0.05]), np.array([-0.3, 0.6, -2.0])]
LANDMARKS = [np.array([3.0, 6.0]), np.array([-1.0, 0.5]), np.array([4.0, -7.0])]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("delta", DELTAS)
def test_compose_jacobian_matches_finite_differences(pose, delta):
    numeric = central_difference(lambda p: odometry.compose(p, delta), pose)
    np.testing.assert_allclose(odometry.compose_jacobian(pose, delta), numeric, atol=1e-8)


@pytest.mark.parametrize("pose", POSES)
def test_compose_maps_the_delta_noise_through_the_rotation(pose):
    """d (p (+) delta) / d delta is Rot(theta), so Rot Sigma Rot^T is the first-order world noise."""
    delta = np.array([0.5, 0.2, 0.1])
    numeric = central_difference(lambda d: odometry.compose(pose, d), delta)
    np.testing.assert_allclose(numeric, models.rotation(pose[2]), atol=1e-8)


@pytest.mark.parametrize("pose", POSES)
def test_the_course_motion_is_composition_with_no_sideways_step(pose):
    """u = (d, alpha) of docs/model.md is the relative pose (d, 0, alpha): an identity across models."""
    np.testing.assert_allclose(odometry.compose(pose, [2.0, 0.0, 0.3]), models.motion(pose, 2.0, 0.3), atol=1e-15)


@pytest.mark.parametrize("pose", POSES)
def test_point_jacobians_match_finite_differences_for_a_stack(pose):
    stack = np.array(LANDMARKS)
    H_pose, H_landmark = odometry.point_jacobians(pose, stack)
    assert H_pose.shape == (3, 2, 3) and H_landmark.shape == (3, 2, 2)
    for i, landmark in enumerate(LANDMARKS):
        np.testing.assert_allclose(
            H_pose[i], central_difference(lambda p: odometry.measure_point(p, landmark), pose), atol=1e-7
        )
        np.testing.assert_allclose(
            H_landmark[i], central_difference(lambda l: odometry.measure_point(pose, l), landmark), atol=1e-7
        )


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("z", [np.array([10.0, -3.0]), np.array([-2.0, 0.5])])
def test_inverse_point_jacobians_match_finite_differences_and_invert(pose, z):
    L_pose, L_z = odometry.inverse_point_jacobians(pose, z)
    np.testing.assert_allclose(L_pose, central_difference(lambda p: odometry.inverse_point(p, z), pose), atol=1e-7)
    np.testing.assert_allclose(L_z, central_difference(lambda zz: odometry.inverse_point(pose, zz), z), atol=1e-7)
    np.testing.assert_allclose(odometry.measure_point(pose, odometry.inverse_point(pose, z)), z, atol=1e-12)


def test_a_point_straight_ahead_by_hand():
    """Heading pi/2 at (1, 1): the landmark (1, 4) is 3 m straight ahead, so z = (3, 0)."""
    pose = np.array([1.0, 1.0, np.pi / 2])
    np.testing.assert_allclose(odometry.measure_point(pose, [1.0, 4.0]), [3.0, 0.0], atol=1e-12)


VP_MODELS = Models(RelativePose(), RobotFramePoint())


def _odometry(delta, sigmas, line):
    return Odometry(np.array(delta, dtype=float), np.diag(np.square(sigmas)), line)


def _points(ids, z, sigma, line):
    z = np.array(z, dtype=float).reshape(-1, 2)
    cov = np.array([np.diag([sigma, 2 * sigma]) ** 2 + 0.1 * sigma**2 for _ in ids]).reshape(-1, 2, 2)
    return Measurement(tuple(ids), z, line, cov)


@pytest.mark.parametrize("k", [8, 110])  # the numpy path, and the in-place trsm / syrk path (state > 200)
@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_engine_in_the_relative_pose_models_matches_the_dense_formulas(update, k):
    """Random problem: a pose, landmarks seen from it, then odometry and partial observations,
    including a landmark seen late; P and x equal the dense EKF to 1e-9 relative."""
    rng = np.random.default_rng(5)
    config = FilterConfig(initial_pose=(0.5, -0.2, 0.3), initial_pose_sigmas=(0.01, 0.02, 0.01), update=update,
                          init_cross_cov="exact")
    engine = EkfSlam(config, VP_MODELS)
    truth = rng.uniform(-10, 10, size=(k, 2))
    pose0 = np.array(config.initial_pose)
    first = _points(range(k - 2), [odometry.measure_point(pose0, l) for l in truth[: k - 2]], 0.3, 1)
    engine.initialise(first)
    for step in range(4):
        x, P = engine.x.copy(), engine.P.copy()
        delta, sigmas = rng.normal(scale=[1.0, 0.2, 0.3]), [0.05, 0.02, 0.01]
        engine.predict(_odometry(delta, sigmas, 10 + step))
        x, P = dense_compose(x, P, delta, np.diag(np.square(sigmas)))
        np.testing.assert_allclose(engine.x, x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(engine.P, P, rtol=1e-9, atol=1e-12)
        ids = [int(j) for j in rng.choice(k - 2, size=3 if k < 50 else 20, replace=False)]
        zs = [odometry.measure_point(engine.x[:3], truth[j]) + rng.normal(scale=0.3, size=2) for j in ids]
        seen = _points(ids, zs, 0.3, 20 + step)
        engine.update(seen)
        slots = [engine.slot(j) for j in ids]
        if update == "batch":
            x, P = dense_point_update(x, P, slots, zs, seen.cov)
        else:
            for s, z_j, Q in zip(slots, zs, seen.cov):
                x, P = dense_point_update(x, P, [s], [z_j], [Q])
        np.testing.assert_allclose(engine.x, x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(engine.P, P, rtol=1e-9, atol=1e-12)
    late = _points([k - 1], [odometry.measure_point(engine.x[:3], truth[k - 1])], 0.3, 40)
    pose, P_before = engine.x[:3].copy(), engine.P.copy()
    engine.update(late)
    L_pose, L_z = odometry.inverse_point_jacobians(pose, late.z[0])
    n = len(P_before)
    np.testing.assert_allclose(engine.P[n:, :n], L_pose @ P_before[:3, :], atol=1e-15)
    np.testing.assert_allclose(engine.P[n:, n:], L_pose @ P_before[:3, :3] @ L_pose.T + L_z @ late.cov[0] @ L_z.T,
                               atol=1e-15)
    assert np.linalg.eigvalsh(engine.P).min() > -1e-12
