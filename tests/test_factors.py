"""The course model as gtsam factors: each factor's residual is the filter's own (its
innovation, its motion noise), its Jacobians are those of the residual (finite differences through
gtsam's retract), and the batch optimum is the one an independent Gauss-Newton finds (numpy only)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, COURSE_TRUTH, SHARED_DATA, slamviz

from slamviz.core.filters import FilterConfig
from slamviz.core.models import course
from slamviz.core.numerics import wrap
from slamviz.core.records import Control, Measurement
from slamviz.dataset import load

gtsam = pytest.importorskip("gtsam", reason="the factors need the optional gtsam package")

from slamviz.studies.batch import solve_batch  # noqa: E402
from slamviz.studies.factors import Factors, control_error, pose_vector, prior_error  # noqa: E402

CONFIG = FilterConfig()


def numeric_tangent_jacobian(f, pose, step=1e-6):
    """d f(pose (+) v) / d v at v = 0, central differences, (+) being gtsam's Pose2 retract."""
    base = gtsam.Pose2(*pose)
    columns = []
    for i in range(3):
        v = np.zeros(3)
        v[i] = step
        plus, minus = pose_vector(base.retract(v)), pose_vector(base.retract(-v))
        columns.append((f(plus) - f(minus)) / (2 * step))
    return np.column_stack(columns)


@pytest.mark.parametrize("seed", range(5))
def test_the_control_residual_and_its_jacobians(seed):
    rng = np.random.default_rng(seed)
    pose, d, alpha = rng.normal(scale=[3, 3, 2]), rng.uniform(0.1, 2), rng.normal(scale=0.5)
    w = rng.normal(scale=[0.25, 0.1, 0.1])
    moved = course.motion(pose, d, alpha) + course.rotation(pose[2]) @ w  # docs/model.md "Motion" with noise w
    e, H_pose, H_moved = control_error(pose, moved, d, alpha)
    np.testing.assert_allclose(e, w, atol=1e-12)  # the residual is the robot-frame noise itself
    np.testing.assert_allclose(H_pose, numeric_tangent_jacobian(lambda p: control_error(p, moved, d, alpha)[0], pose), atol=1e-7)
    np.testing.assert_allclose(H_moved, numeric_tangent_jacobian(lambda p: control_error(pose, p, d, alpha)[0], moved), atol=1e-7)


def test_the_prior_residual_is_world_frame_and_its_jacobian():
    mean, pose = np.array([1.0, -2.0, 3.1]), np.array([1.3, -2.2, -3.1])
    e, H = prior_error(mean, pose)
    np.testing.assert_allclose(e, [0.3, -0.2, wrap(-6.2)], atol=1e-12)
    np.testing.assert_allclose(H, numeric_tangent_jacobian(lambda p: prior_error(mean, p)[0], pose), atol=1e-7)


def test_a_between_factor_on_the_control_is_not_the_course_density():
    """Why the control is a factor of its own: gtsam's BetweenFactorPose2 on (d, 0, alpha) whitens
    its error in the frame after the turn, so the same noise w costs a different error."""
    pose, d, alpha, w = np.zeros(3), 1.0, 0.5, np.array([0.2, 0.0, 0.0])
    moved = course.motion(pose, d, alpha) + course.rotation(pose[2]) @ w
    between = gtsam.BetweenFactorPose2(0, 1, gtsam.Pose2(d, 0.0, alpha), gtsam.noiseModel.Unit.Create(3))
    values = gtsam.Values()
    values.insert(0, gtsam.Pose2(*pose))
    values.insert(1, gtsam.Pose2(*moved))
    assert np.abs(between.unwhitenedError(values) - w).max() > 0.05


def step_factors(folder, z, pose, landmark):
    """The factors of a course file whose first line measures two landmarks at z, at (pose, landmark)."""
    path = folder / "one.txt"
    path.write_text(f"{float(z[0])!r} {float(z[1])!r} " * 2 + "\n")
    dataset = load(path)
    factors = Factors(dataset, CONFIG.sigmas, tuple(pose), CONFIG.initial_pose_sigmas)
    _, values = factors.start()
    graph, _ = factors.add(dataset.first, values.atPose2)
    for j in (0, 1):
        values.insert(factors.L(j), np.asarray(landmark, dtype=np.float64))
    return graph, values


def test_a_sighting_residual_is_the_filters_innovation(tmp_path):
    """The bearing-range factor's error at (pose, l) is -nu, nu = z - z_hat (docs/model.md "Measurement"),
    the bearing wrapped across +-pi too."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        pose, landmark = rng.normal(scale=[2, 2, 3]), rng.normal(scale=6, size=2)
        z = course.measure(pose, landmark) + rng.normal(scale=[0.5, 0.1])
        z[0] = wrap(z[0])
        graph, values = step_factors(tmp_path, z, pose, landmark)
        nu = course.innovation(z, course.measure(pose, landmark))
        np.testing.assert_allclose(graph.at(0).unwhitenedError(values), -nu, atol=1e-12)


def course_problem(dataset, x):
    """(r, J, n, ids): the whitened residuals of the course problem at x = (poses (n, 3), landmarks
    (m, 2)) flat and their Jacobian in those (world-frame) coordinates, written from docs/model.md alone:
    the prior in the world frame, each control's robot-frame noise Rot(theta)^T (p' - motion(p, u)),
    each sighting's innovation z - h(p, l) (with H, docs/model.md "Measurement")."""
    s = CONFIG.sigmas
    ids = sorted({j for r in (dataset.first, *dataset.records) if isinstance(r, Measurement) for j in r.landmark_ids})
    n = sum(isinstance(r, Control) for r in dataset.records) + 1
    poses = x[: 3 * n].reshape(n, 3)
    column = {j: 3 * n + 2 * i for i, j in enumerate(ids)}
    rows, blocks = [], []  # residual blocks, and each one's Jacobian row block

    def add(r, parts):
        J = np.zeros((len(r), len(x)))
        for at, block in parts:
            J[:, at: at + block.shape[1]] += block
        rows.append(r)
        blocks.append(J)

    prior = poses[0] - np.array(CONFIG.initial_pose)
    prior[2] = wrap(prior[2])
    sigma = np.array(CONFIG.initial_pose_sigmas)
    add(prior / sigma, [(0, np.diag(1 / sigma))])
    k = 0
    for record in (dataset.first, *dataset.records):
        if isinstance(record, Control):
            p, q = poses[k], poses[k + 1]
            delta = q - course.motion(p, record.d, record.alpha)
            delta[2] = wrap(delta[2])
            c, sn = np.cos(p[2]), np.sin(p[2])
            Rt = course.rotation(p[2]).T
            dRt = np.array([[-sn, c, 0.0], [-c, -sn, 0.0], [0.0, 0.0, 0.0]])  # d Rot(theta)^T / d theta
            J_p = -Rt @ course.motion_jacobian(p, record.d)
            J_p[:, 2] += dRt @ delta
            w = 1 / np.array([s.sigma_x, s.sigma_y, s.sigma_alpha])
            add(w * (Rt @ delta), [(3 * k, w[:, None] * J_p), (3 * k + 3, w[:, None] * Rt)])
            k += 1
            continue
        for j, z in zip(record.landmark_ids, record.z):
            l = x[column[j]: column[j] + 2]
            H_p, H_l = course.measurement_jacobians(poses[k], l)
            w = 1 / np.array([s.sigma_beta, s.sigma_r])
            add(w * course.innovation(z, course.measure(poses[k], l)), [(3 * k, -w[:, None] * H_p), (column[j], -w[:, None] * H_l)])
    return np.concatenate(rows), np.vstack(blocks), n, ids


def gauss_newton(dataset, x):
    """Gauss-Newton on ``course_problem`` until the step is below 1e-12."""
    for _ in range(30):
        r, J, _, _ = course_problem(dataset, x)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        x = x + step
        if np.abs(step).max() < 1e-12:
            return x
    raise AssertionError("Gauss-Newton did not converge")


def test_the_course_problems_jacobian_is_its_residuals_derivative():
    """The test's own Jacobian against central differences, so that its Gauss-Newton below is right."""
    dataset = load(BUNDLED_DATA)
    n = len(dataset.records) // 2 + 1
    x = np.concatenate([np.random.default_rng(2).normal(scale=[3, 3, 1], size=(n, 3)).ravel(), np.arange(12.0)])
    _, J, _, _ = course_problem(dataset, x)
    for i in range(0, len(x), 7):
        dx = np.zeros(len(x))
        dx[i] = 1e-6
        numeric = (course_problem(dataset, x + dx)[0] - course_problem(dataset, x - dx)[0]) / 2e-6
        np.testing.assert_allclose(J[:, i], numeric, rtol=1e-5, atol=1e-4)


def test_the_batch_optimum_is_an_independent_gauss_newtons():
    dataset = load(BUNDLED_DATA)
    assert dataset.k == 6
    batch = solve_batch(dataset, CONFIG)
    ids = sorted(batch.landmarks)
    start = np.concatenate([batch.poses.ravel(), np.ravel([batch.landmarks[j] for j in ids])])
    start = start + np.random.default_rng(1).normal(scale=0.01, size=len(start))  # a little off: GN must find its own way
    found = gauss_newton(dataset, start)
    r, _, n, gn_ids = course_problem(dataset, found)
    assert gn_ids == ids
    np.testing.assert_allclose(batch.poses, found[: 3 * n].reshape(n, 3), atol=1e-6)
    np.testing.assert_allclose([batch.landmarks[j] for j in ids], found[3 * n:].reshape(-1, 2), atol=1e-6)
    assert batch.error == pytest.approx(0.5 * r @ r, rel=1e-9)


def test_compare_runs_on_the_bundled_course_data_with_its_truth(tmp_path):
    result = slamviz("compare", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--json", "--save", str(tmp_path / "c.rrd"))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["poses"] == 30 and report["landmarks"] == 6
    ekf, batch = report["against_truth"]["ekf"], report["against_truth"]["batch"]
    assert batch["landmark_rms_m"] < ekf["landmark_rms_m"]  # the optimum uses every sighting at its best pose
    assert 0 < report["ellipse_ratio"] < 1  # the EKF's ellipses are smaller than the optimum's marginals


#: Each course file's true landmarks, in measurement order (../shared/data/README.md).
YEARS_TRUTH = {"course_data.txt": COURSE_TRUTH, "course_data_2019.txt": COURSE_TRUTH,
               "course_data_2017.txt": "6,6;6,12;10,6;10,12;14,6;14,12"}


@pytest.mark.parametrize("name", sorted(YEARS_TRUTH))
def test_compare_runs_on_every_course_file_year_beside_its_truth(tmp_path, name):
    path = SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"{path} is not present")
    result = slamviz("compare", str(path), "--truth", YEARS_TRUTH[name], "--json", "--save", str(tmp_path / "c.rrd"))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["landmarks"] == 6
    ekf, batch = report["against_truth"]["ekf"], report["against_truth"]["batch"]
    assert ekf["landmark_rms_m"] < 1 and batch["landmark_rms_m"] < 1  # the truth is this file's
    assert np.isfinite([ekf["landmark_nees_per_dof"], batch["landmark_nees_per_dof"], report["ellipse_ratio"]]).all()


def test_both_solutions_are_scored_against_the_truth_on_the_same_landmarks(tmp_path):
    """A bearing-only EKF places few of the landmarks the optimum has: the table says so and
    scores both on those (an attack found the optimum's row over all 20, the EKF's over 1)."""
    quiet = ("x", "0.05"), ("y", "0.02"), ("alpha", "0.01")  # odometry a bearing-only map can be made from (docs/models.md)
    made = slamviz("simulate", "loop", "--sensor", "bearing", "--range", "8", "-o", str(tmp_path / "b.txt"),
                   *(a for k, v in quiet for a in (f"--sim-sigma-{k}", v)))
    assert made.returncode == 0, made.stderr
    result = slamviz("compare", str(tmp_path / "b.txt"), "--save", str(tmp_path / "b.rrd"), *(a for k, v in quiet for a in (f"--sigma-{k}", v)))
    assert result.returncode == 0, result.stderr
    placed = int(result.stdout.split("landmark")[0].split(", ")[-1])
    assert 0 < placed < 20
    assert f"(the EKF placed {placed} of the optimum's 20: both are scored on those)" in result.stdout.splitlines()[0]
