"""Each Jacobian of models.py against central finite differences of its function."""

from __future__ import annotations

import numpy as np
import pytest

from slamviz.core.models import course as models

RNG = np.random.default_rng(7)


def central_difference(f, x0: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d f / d x at x0, column by column, with f's bearing outputs compared unwrapped."""
    cols = []
    for i in range(len(x0)):
        step = np.zeros_like(x0)
        step[i] = h
        cols.append((np.asarray(f(x0 + step)) - np.asarray(f(x0 - step))) / (2 * h))
    return np.stack(cols, axis=1)


POSES = [np.array([0.0, 0.0, 0.0]), np.array([1.5, -2.0, 2.5]), np.array([-3.0, 4.0, -1.2])]
LANDMARKS = [np.array([3.0, 6.0]), np.array([-1.0, 0.5]), np.array([4.0, -7.0])]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("d", [0.0, 1.0, 3.0])
def test_motion_jacobian_matches_finite_differences(pose, d):
    numeric = central_difference(lambda p: models.motion(p, d, 0.3), pose)
    np.testing.assert_allclose(models.motion_jacobian(pose, d), numeric, atol=1e-8)


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("landmark", LANDMARKS)
def test_measurement_jacobians_match_finite_differences(pose, landmark):
    H_pose, H_landmark = models.measurement_jacobians(pose, landmark)

    def z_unwrapped(p, l):
        # Difference the bearing relative to its value at the centre, so wrapping cannot jump.
        z = models.measure(p, l)
        z0 = models.measure(pose, landmark)
        return np.array([z0[0] + models.wrap(z[0] - z0[0]), z[1]])

    np.testing.assert_allclose(
        H_pose, central_difference(lambda p: z_unwrapped(p, landmark), pose), atol=1e-7
    )
    np.testing.assert_allclose(
        H_landmark, central_difference(lambda l: z_unwrapped(pose, l), landmark), atol=1e-7
    )


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("z", [np.array([0.4, 2.0]), np.array([-2.9, 6.5]), np.array([3.1, 0.7])])
def test_initialisation_jacobians_match_finite_differences(pose, z):
    L_pose, L_z = models.inverse_measure_jacobians(pose, z)
    np.testing.assert_allclose(
        L_pose, central_difference(lambda p: models.inverse_measure(p, z), pose), atol=1e-7
    )
    np.testing.assert_allclose(
        L_z, central_difference(lambda zz: models.inverse_measure(pose, zz), z), atol=1e-7
    )


def test_inverse_measure_inverts_measure():
    for pose in POSES:
        for landmark in LANDMARKS:
            z = models.measure(pose, landmark)
            np.testing.assert_allclose(models.inverse_measure(pose, z), landmark, atol=1e-12)


def test_motion_noise_world_rotates_the_robot_frame_noise():
    R = np.diag([0.25, 0.1, 0.1]) ** 2
    # Heading pi/2: the robot's forward axis is the world's y axis.
    R_world = models.motion_noise_world(np.pi / 2, R)
    np.testing.assert_allclose(R_world, np.diag([0.1**2, 0.25**2, 0.1**2]), atol=1e-15)


@pytest.mark.parametrize(
    "angle, expected",
    [(0.0, 0.0), (np.pi, -np.pi), (-np.pi, -np.pi), (3 * np.pi / 2, -np.pi / 2), (-7.0, -7.0 + 2 * np.pi)],
)
def test_wrap_maps_into_half_open_interval(angle, expected):
    assert models.wrap(angle) == pytest.approx(expected, abs=1e-12)
    assert -np.pi <= models.wrap(angle) < np.pi


def test_bearing_innovation_wraps_across_pi():
    # Predicted bearing just below +pi, measured just above -pi: the true difference is small.
    z_hat = np.array([np.pi - 0.01, 5.0])
    z = np.array([-np.pi + 0.02, 5.1])
    np.testing.assert_allclose(models.innovation(z, z_hat), [0.03, 0.1], atol=1e-12)
    np.testing.assert_allclose(models.innovation(z_hat, z), [-0.03, -0.1], atol=1e-12)
