"""Every registered model family and filter form through the generic checks, none named here:
each Jacobian against central finite differences, the engine's invariants in each family (P
symmetric and positive semi-definite after an update, a predict touching only the pose rows and
columns), and each filter form's invariants on the bundled run."""

from __future__ import annotations

import typing

import numpy as np
import pytest
from conftest import BUNDLED_DATA
from test_models import central_difference

from slamviz.core.filters import FILTERS, FilterConfig, filter_for
from slamviz.core.filters.ekf import EkfSlam
from slamviz.core.filters.jacobians import translation_column, unobservable_basis
from slamviz.core.models import FAMILIES, Invertible
from slamviz.core.models.anchored import Anchors
from slamviz.core.models.sigmas import Sigmas
from slamviz.core.numerics import wrap
from slamviz.core.records import Control, Measurement, Odometry
from slamviz.core.steps import PoseBelief, PredictStep, StateSnapshot
from slamviz.dataset import load

RNG = np.random.default_rng(27)
POSE = np.array([0.7, -1.2, 0.4])
LANDMARKS = np.array([[4.0, 2.0], [-3.0, 5.0], [1.0, -6.0]])
#: A control of each record type a motion model may take, found from its ``move`` annotation.
CONTROLS = {
    Control: Control(1.5, 0.2, 1),
    Odometry: Odometry(np.array([1.2, 0.3, 0.1]), np.diag([0.04, 0.01, 0.002]), 1),
}


def models_of(family):
    return family.make(Sigmas())


def control_for(motion):
    hints = typing.get_type_hints(type(motion).move)
    return CONTROLS[hints["control"]] if hints.get("control") in CONTROLS else next(iter(CONTROLS.values()))


def measurement_for(models, ids, z):
    """A measurement of ``ids`` at z, with a noise of its own for models whose records carry it."""
    d = z.shape[1]
    cov = np.broadcast_to(np.eye(d) * 0.01, (len(ids), d, d)).copy()
    return Measurement(tuple(ids), z, 1, cov)


def angles(models) -> np.ndarray:
    return np.array([is_angle for _, is_angle in models.measurement.components])


def unwrapped(models, f, centre):
    """f with its angle outputs taken relative to f(centre): finite differences never jump."""
    base = np.asarray(f(centre), dtype=np.float64)
    a = angles(models)

    def g(x):
        out = np.asarray(f(x), dtype=np.float64).copy()
        out[..., a] = base[..., a] + wrap(out[..., a] - base[..., a])
        return out

    return g


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_motion_jacobian_matches_finite_differences(name):
    models = models_of(FAMILIES[name])
    control = control_for(models.motion)
    moved, G, R_world = models.motion.move(POSE, control)
    np.testing.assert_allclose(G, central_difference(lambda p: models.motion.move(p, control)[0], POSE), atol=1e-7)
    assert np.allclose(R_world, R_world.T) and np.linalg.eigvalsh(R_world).min() >= 0


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_measurement_jacobians_match_finite_differences(name):
    models = models_of(FAMILIES[name])
    d = len(models.measurement.components)
    z_hat, H_pose, H_landmark = models.measurement.predict(POSE, LANDMARKS)
    assert z_hat.shape == (3, d) and H_pose.shape == (3, d, 3) and H_landmark.shape == (3, d, 2)
    for i, l in enumerate(LANDMARKS):
        h_pose = unwrapped(models, lambda p, l=l: models.measurement.predict(p, l[None])[0][0], POSE)
        h_landmark = unwrapped(models, lambda q: models.measurement.predict(POSE, q[None])[0][0], l)
        np.testing.assert_allclose(H_pose[i], central_difference(h_pose, POSE), atol=1e-7)
        np.testing.assert_allclose(H_landmark[i], central_difference(h_landmark, l), atol=1e-7)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_motion_jacobian_has_the_form_the_consistent_jacobians_write(name):
    """G = [[I_2, J (p' - p)], [0, 1]] (``filters.jacobians.translation_column``), the form FEJ's
    and OC's motion Jacobian takes with the first estimates in place of p."""
    models = models_of(FAMILIES[name])
    moved, G, _ = models.motion.move(POSE, control_for(models.motion))
    np.testing.assert_allclose(G, translation_column(POSE, moved), atol=1e-12)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_measurement_jacobian_is_zero_along_the_unobservable_directions(name):
    """H N = 0 with N = [[I_2, J p], [0, 1], [I_2, J l]] at the point H is evaluated at: a
    measurement never tells where the world is, nor how it is turned (ALGORITHMS.md)."""
    models = models_of(FAMILIES[name])
    _, H_pose, H_landmark = models.measurement.predict(POSE, LANDMARKS)
    H = np.concatenate([H_pose, H_landmark], axis=-1)
    np.testing.assert_allclose(H @ unobservable_basis(POSE, LANDMARKS), 0.0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_initialiser_places_a_landmark_where_noise_free_observations_put_it(name):
    """Observed from poses along an arc (at once for a model one observation inverts, after
    enough of them for a delayed one, from its anchor for an anchored one): placed once, at the landmark."""
    models = models_of(FAMILIES[name])
    initialiser = models.measurement.initialiser()
    d = len(models.measurement.components)
    anchor, point = None, None
    for k, t in enumerate(np.linspace(0.0, 3.0, 12)):
        pose = np.array([6 * np.cos(t) - 6, 6 * np.sin(t), t])
        z = models.measurement.predict(pose, LANDMARKS[:1])[0]
        if anchor is not None:
            if (found := initialiser.resolve(5, anchor, pose, np.eye(5) * 1e-8, z[0], np.eye(d) * 1e-6)) is not None:
                point = found[0]
                initialiser.resolved(5)
                break
        elif placed := initialiser.place(PoseBelief(pose, np.eye(3) * 1e-8), (5,), z, np.eye(d)[None] * 1e-6):
            assert [p.landmark for p in placed] == [5]
            if not isinstance(initialiser, Anchors):
                point = placed[0].mean
                break
            anchor = placed[0].mean
    assert point is not None and initialiser.waiting() == {}
    assert k == 0 or not isinstance(models.measurement, Invertible)  # an invertible model places at once
    np.testing.assert_allclose(point, LANDMARKS[0], atol=1e-5)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_an_invertible_models_initialisation_inverts_its_prediction(name):
    models = models_of(FAMILIES[name])
    if not isinstance(models.measurement, Invertible):
        pytest.skip(f"{name}: one observation does not fix a landmark (the initialiser test above covers it)")
    z = models.measurement.predict(POSE, LANDMARKS[:1])[0][0]
    l, L_pose, L_z = models.measurement.initialise(POSE, z)
    np.testing.assert_allclose(l, LANDMARKS[0], atol=1e-12)
    np.testing.assert_allclose(L_pose, central_difference(lambda p: models.measurement.initialise(p, z)[0], POSE), atol=1e-7)
    np.testing.assert_allclose(L_z, central_difference(lambda q: models.measurement.initialise(POSE, q)[0], z), atol=1e-7)


def held_engine(models) -> EkfSlam:
    """An engine holding POSE and LANDMARKS with a random, fully correlated P."""
    n = 3 + 2 * len(LANDMARKS)
    A = RNG.normal(size=(n, n)) * 0.1
    P = A @ A.T + np.eye(n) * 0.01
    return EkfSlam.holding(StateSnapshot(np.concatenate([POSE, LANDMARKS.ravel()]), P, (0, 1, 2)), FilterConfig(), models)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_predict_touches_only_the_pose_rows_and_an_update_keeps_P_symmetric_and_psd(name):
    models = models_of(FAMILIES[name])
    engine = held_engine(models)
    before = engine.P.copy()
    engine.predict(control_for(models.motion))
    after = engine.P
    np.testing.assert_array_equal(after[3:, 3:], before[3:, 3:])
    assert not np.array_equal(after[:3, :3], before[:3, :3])
    z_hat = models.measurement.predict(engine.x[:3].copy(), engine.landmark_means()[:2])[0]
    step = engine.update(measurement_for(models, (0, 1), z_hat + 0.01))
    P = engine.P
    assert step.dof == 2 * len(models.measurement.components)
    assert np.array_equal(P, P.T) and np.linalg.eigvalsh(P).min() > 0
    assert np.all(np.diagonal(P) <= np.diagonal(after) + 1e-12)  # a correction never adds uncertainty


@pytest.mark.parametrize("form", sorted(FILTERS))
def test_every_filter_form_keeps_its_invariants_on_the_bundled_run(form):
    data = load(BUNDLED_DATA)
    engine = filter_for(data, FilterConfig(form=form))
    from slamviz.core.run import run_steps

    before = None
    for step in run_steps(engine, data):
        P = engine.P
        if isinstance(step, PredictStep) and before is not None and len(before) == len(P):
            np.testing.assert_array_equal(P[3:, 3:], before[3:, 3:])
        assert np.array_equal(P, P.T) and np.linalg.eigvalsh(P).min() > 0
        before = P.copy()
