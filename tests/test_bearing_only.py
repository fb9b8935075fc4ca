"""Bearing-only SLAM: the 1-component model against finite differences, the triangulation against
hand-made rays, the log format's bearing-only lines read back, and the command line end to end."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import rrd
from inprocess import one_line_error, run_cli
from test_models import central_difference

import slamviz
from slamviz.cli import build_parser
from slamviz.cli.options import config_from_args, load_inputs
from slamviz.core.filters import (
    FILTERS,
    EkfSlam,
    FilterConfig,
    Forgetting,
    HoldsAnchors,
    capability,
    filter_for,
    unplaced,
)
from slamviz.core.models.anchored import Anchors
from slamviz.core.models.bearing_only import bearing_only_models, measure_bearing, meet, ray_line, triangulate
from slamviz.core.models.course import wrap
from slamviz.core.models.sigmas import Sigmas
from slamviz.core.records import Control, Measurement
from slamviz.core.run import run, run_steps
from slamviz.core.steps import PoseBelief, PredictStep, StateSnapshot, UpdateStep
from slamviz.dataset.log import format_log, parse_log
from slamviz.dataset.simulate import Scenario, Sensor
from slamviz.sinks.console import run_notes

POSES = [np.array([0.0, 0.0, 0.0]), np.array([1.5, -2.0, 2.5]), np.array([-3.0, 4.0, -1.2])]
LANDMARK = np.array([6.0, 4.0])


@pytest.mark.parametrize("pose", POSES)
def test_bearing_jacobians_match_finite_differences(pose):
    z_hat, H_pose, H_landmark = measure_bearing(pose, LANDMARK[None])
    assert z_hat.shape == (1, 1) and H_pose.shape == (1, 1, 3) and H_landmark.shape == (1, 1, 2)

    def unwrapped(p, l):  # the bearing relative to its value at the centre: no jump across pi
        return z_hat[0] + wrap(measure_bearing(p, l[None])[0][0] - z_hat[0])

    np.testing.assert_allclose(H_pose[0], central_difference(lambda p: unwrapped(p, LANDMARK), pose), atol=1e-7)
    np.testing.assert_allclose(H_landmark[0], central_difference(lambda l: unwrapped(pose, l), LANDMARK), atol=1e-7)


def test_triangulation_meets_the_rays_and_refuses_parallel_or_backward_ones():
    poses = np.array([[0.0, 0.0, 0.3], [2.0, 0.0, -0.2], [4.0, 1.0, 1.0]])
    bearings = np.array([measure_bearing(p, LANDMARK[None])[0][0] for p in poses])
    np.testing.assert_allclose(triangulate(poses, bearings, np.radians(5)), LANDMARK, atol=1e-9)
    assert triangulate(poses[:2], bearings[:2], np.radians(80)) is None  # too little parallax
    behind = bearings + np.pi  # every ray pointing away from the point they meet at
    assert triangulate(poses, wrap(behind), np.radians(5)) is None


@pytest.mark.parametrize("pose", POSES)
def test_a_rays_line_matches_finite_differences(pose):
    beta = 0.4
    a, G_pose, G_z = ray_line(pose, beta)
    assert abs(np.array([-np.sin(a[0]), np.cos(a[0])]) @ pose[:2] - a[1]) < 1e-12  # the robot is on its line
    np.testing.assert_allclose(G_pose, central_difference(lambda p: ray_line(p, beta)[0], pose), atol=1e-7)
    np.testing.assert_allclose(G_z, central_difference(lambda b: ray_line(pose, b[0])[0], np.array([beta])), atol=1e-7)


def test_two_rays_meet_at_the_landmark_with_the_jacobians_of_finite_differences():
    first, now = np.array([0.0, 0.0, 0.3]), np.array([3.0, -2.0, -0.2])
    betas = [float(measure_bearing(p, LANDMARK[None])[0][0, 0]) for p in (first, now)]
    a = ray_line(first, betas[0])[0]
    l, F_a, F_pose, F_z = meet(a, first[:2], now, betas[1], np.radians(5))
    np.testing.assert_allclose(l, LANDMARK, atol=1e-12)
    np.testing.assert_allclose(F_a, central_difference(lambda q: meet(q, first[:2], now, betas[1], 0.0)[0], a), atol=1e-6)
    np.testing.assert_allclose(F_pose, central_difference(lambda p: meet(a, first[:2], p, betas[1], 0.0)[0], now), atol=1e-6)
    np.testing.assert_allclose(F_z, central_difference(lambda b: meet(a, first[:2], now, b[0], 0.0)[0], np.array([betas[1]])), atol=1e-6)


def test_rays_too_close_in_angle_or_meeting_behind_do_not_meet():
    first, now = np.array([0.0, 0.0, 0.0]), np.array([0.2, 0.0, 0.0])
    betas = [float(measure_bearing(p, LANDMARK[None])[0][0, 0]) for p in (first, now)]
    a = ray_line(first, betas[0])[0]
    assert meet(a, first[:2], now, betas[1], np.radians(5)) is None  # 0.9 degrees apart
    assert meet(a, first[:2], now, betas[1], np.radians(0.5)) is not None
    assert meet(ray_line(first, betas[0] + np.pi)[0], first[:2], now, betas[1] + np.pi, np.radians(0.5)) is None


def test_an_anchor_made_a_point_is_the_first_order_law_of_the_joint_state():
    """Landmark 7 first seen from p_0 enters as its ray's line a (L0 is a point already, correlated
    with the pose); after a move it is seen again and becomes l = f(a, p, z). The engine's P must be
    the dense first-order law step by step: augment with G, move with F, resolve with T."""
    models = bearing_only_models(Sigmas(sigma_x=0.001, sigma_y=0.001, sigma_alpha=0.001, sigma_beta=0.002))
    Q = np.array([[0.002**2]])
    x0 = np.array([0.0, 0.0, 0.3, -2.0, 5.0])
    A = np.random.default_rng(3).normal(size=(5, 5)) * 0.01
    P0 = A @ A.T + np.eye(5) * 1e-6
    engine = EkfSlam.holding(StateSnapshot(x0, P0, (0,)), FilterConfig(), models)
    z_first = measure_bearing(x0[:3], LANDMARK[None])[0]
    step = engine.update(Measurement((7,), z_first, 2))
    assert step.initialised == () and engine.landmark_ids == (0,) and unplaced(engine) == {7: 1}
    np.testing.assert_array_equal(engine.P, P0)  # the anchor is out of every view: the exact marginal
    a, G_pose, G_z = ray_line(x0[:3], float(z_first[0, 0]))
    G = np.vstack([np.eye(5), np.hstack([G_pose, np.zeros((2, 2))])])
    P1 = G @ P0 @ G.T
    P1[5:, 5:] += G_z @ Q @ G_z.T
    control = Control(3.5, -0.6, 3)
    moved, F_motion, R_world = models.motion.move(x0[:3], control)
    engine.predict(control)
    F = np.eye(7)
    F[:3, :3] = F_motion
    P2 = F @ P1 @ F.T
    P2[:3, :3] += R_world
    z_now = measure_bearing(moved, LANDMARK[None])[0]
    step = engine.update(Measurement((7,), z_now, 4))
    assert step.initialised == (7,) and engine.landmark_ids == (0, 7) and unplaced(engine) == {}
    l, F_a, F_pose, F_z = meet(a, x0[:2], moved, float(z_now[0, 0]), np.radians(5))
    T = np.eye(7)
    T[5:, :3], T[5:, 5:] = F_pose, F_a
    P3 = T @ P2 @ T.T
    P3[5:, 5:] += F_z @ Q @ F_z.T
    np.testing.assert_allclose(engine.x, np.concatenate([moved, x0[3:], l]), atol=1e-12)
    np.testing.assert_allclose(engine.P, P3, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(engine.x[5:], LANDMARK, atol=1e-9)  # noise-free bearings: the landmark


def test_a_bearing_only_log_reads_back_as_written(tmp_path):
    (tmp_path / "b.log").write_text(
        "slamviz-log 1\nsetting sensor bearing\nlandmark 0 5.0 1.0\nlandmark 1 2.0 -3.0\n"
        "observe 0 0.2 1 -1.1\ncontrol 1.0 0.1\nobserve 1 -1.2\n"
    )
    data = slamviz.load(tmp_path / "b.log")
    assert data.model == "bearing-only" and data.first.z.shape == (2, 1)
    np.testing.assert_array_equal(data.first.z[:, 0], [0.2, -1.1])
    again = parse_log(tmp_path / "c.log", format_log(data.first, data.records, data.truth, data.settings).splitlines())
    assert again.model == "bearing-only" and np.array_equal(again.records[1].z, data.records[1].z)


@pytest.mark.parametrize("line, message", [
    ("observe 0 0.2 7.0", "pairs ID BETA"),  # a range where the log says bearings only
    ("scan 0.2 0.3", "observe lines in a bearing-only log"),
])
def test_a_bearing_only_log_refuses_what_it_cannot_hold(tmp_path, capsys, line, message):
    (tmp_path / "b.log").write_text(f"slamviz-log 1\nsetting sensor bearing\n{line}\n")
    one_line_error(*run_cli(capsys, "eval", tmp_path / "b.log"), "b.log:3", message)


def test_the_sensor_setting_comes_before_the_records(tmp_path, capsys):
    (tmp_path / "b.log").write_text("slamviz-log 1\nobserve 0 0.2 7.0\nsetting sensor bearing\n")
    one_line_error(*run_cli(capsys, "eval", tmp_path / "b.log"), "b.log:3", "before the first record")


def test_simulate_then_play_draws_each_bearing_as_a_ray(tmp_path, capsys):
    data, out = tmp_path / "b.log", tmp_path / "b.rrd"
    quiet = {"x": "0.1", "y": "0.05", "alpha": "0.03"}  # odometry a bearing-only map can be made from (docs/models.md)
    code, _, err = run_cli(capsys, "simulate", "random", "--landmarks", "12", "--steps", "20", "--sensor", "bearing", "-o", data,
                           "--start-sigmas", "0.001,0.001,0.001", *(a for k, v in quiet.items() for a in (f"--sim-sigma-{k}", v)))
    assert code == 0, err
    one_line_error(*run_cli(capsys, "simulate", "random", "--sensor", "bearing", "--format", "course", "-o", tmp_path / "c.txt"),
                   "a bearing-only run needs --format log")
    code, _, err = run_cli(capsys, "play", data, "--save", out, "--pose-sigmas", "0.001,0.001,0.001",
                           *(a for k, v in quiet.items() for a in (f"--sigma-{k}", v)))
    assert code == 0, err
    rays = [row for step, row in rrd.rows(out, "world/measurements") if step is not None]
    assert rays and all(len(strip) == 2 for row in rays for strip in rrd.strips(row))
    pending = {step: rrd.strips(row) for step, row in rrd.rows(out, "world/landmarks/pending") if step is not None}
    argv = ["play", str(data), "--pose-sigmas", "0.001,0.001,0.001", *(a for k, v in quiet.items() for a in (f"--sigma-{k}", v))]
    args = build_parser(argv).parse_args(argv)
    dataset = load_inputs(args)
    engine = filter_for(dataset, config_from_args(args, dataset))
    waiting = {k: dict(engine.anchored) for k, step in enumerate(run_steps(engine, dataset)) if not isinstance(step, PredictStep)}
    assert set(pending) == set(waiting) and len(waiting[0]) == 12 and not waiting[max(waiting)]
    for k, strips in pending.items():  # each first ray from where its landmark was first seen, 50 m of it
        starts = sorted(tuple(np.round(strip[0], 6)) for strip in strips)
        assert starts == sorted(tuple(np.round(origin, 6)) for origin in waiting[k].values())
        assert all(np.hypot(*np.subtract(strip[1], strip[0])) == pytest.approx(50.0) for strip in strips)
    assert "- /world/landmarks/pending" in rrd.view_contents(out)["History (all past steps)"]
    texts = [row["TextDocument:text"][0] for step, row in rrd.rows(out, "narration") if step is not None]
    corrections = [line for text in texts for line in text.splitlines() if line.startswith("- **L")]
    assert corrections and all("for 1 dof" in line for line in corrections)  # a bearing's NIS has one degree
    one_line_error(*run_cli(capsys, "eval", data, "--association", "jcbb"), "needs a sensor one observation of which fixes")
    one_line_error(*run_cli(capsys, "eval", data, "--jacobians", "first-estimate"), "enters as its first sighting's locus")


def test_the_legend_names_what_each_sensor_draws():
    from slamviz.core.models import FAMILIES
    from slamviz.core.models.sigmas import Sigmas
    from slamviz.sinks.rerun.legend import legend_entries

    words = {name: FAMILIES[name].make(Sigmas()).sighting for name in FAMILIES}
    assert words == {"course": "rays to the measured points", "relative-pose": "rays to the measured points",
                     "range-only": "range rings around the robot", "bearing-only": "bearing rays from the robot"}
    bearing = FAMILIES["bearing-only"].make(Sigmas())
    said = [w for _, w in legend_entries(False, False, None, False, bearing)]
    assert "bearing rays from the robot" in said and "first ray of a landmark not yet placed" in said
    course = FAMILIES["course"].make(Sigmas())
    assert "first ray of a landmark not yet placed" not in [w for _, w in legend_entries(False, False, None, False, course)]


def test_a_bearing_noise_below_double_precisions_reach_is_no_traceback(tmp_path, capsys):
    """sigma_beta = 1e-160: its variance (1e-320) is a denormal, so the config accepts it, but its
    inverse overflows. Found by an attack: LAPACK printed to stdout and lstsq raised. A landmark
    that can't be weighed waits; the JSON stays strict."""
    data = tmp_path / "b.log"
    code, _, err = run_cli(capsys, "simulate", "random", "--landmarks", "8", "--steps", "12", "--sensor", "bearing", "-o", data)
    assert code == 0, err
    code, out, err = run_cli(capsys, "eval", data, "--sigma-beta", "1e-160", "--json")
    assert code == 0 and err == "", err
    from inprocess import strict_json

    assert strict_json(out)["landmark_ids"] == []


def test_landmarks_never_placed_are_said_not_left_out_silently(tmp_path, capsys):
    """The course world's bearings with the course's odometry never pass the fit's test: eval and
    play say so (with each landmark's observations) instead of an empty table."""
    import json

    data = tmp_path / "b.log"
    code, _, err = run_cli(capsys, "simulate", "course", "--sensor", "bearing", "-o", data)
    assert code == 0, err
    code, out, err = run_cli(capsys, "eval", data, "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["landmark_ids"] == [] and report["unplaced"] == {str(j): 30 for j in range(6)}
    code, out, err = run_cli(capsys, "eval", data)
    said = [line for line in out.splitlines() if "never placed" in line]
    assert said == [said[0]] and "6 landmarks observed but never placed (observations: L0 30," in said[0]
    assert "none is in the map, so the pose is dead reckoning" in said[0]
    code, out, err = run_cli(capsys, "play", data, "--save", tmp_path / "b.rrd")
    assert code == 0 and "6 landmarks observed but never placed" in out + err


@pytest.mark.parametrize("form", sorted(FILTERS))
def test_every_filter_form_maps_a_bearing_only_world_as_the_full_form_does(form):
    """Anchors are stored but not shown: a variant (``--form joseph``) and the compressed form
    (``--form compressed``) must work on the stored state, and agree with the full form."""
    small = Sigmas(0.05, 0.02, 0.01)
    data = Scenario("loop", landmarks=30, steps=60, sensor=Sensor(15.0, bearing_only=True), sigmas=small).run().dataset()
    config = FilterConfig(sigmas=small, form=form)
    full, other = filter_for(data, dataclasses.replace(config, form="full")), filter_for(data, config)
    waited = 0
    for _ in zip(run_steps(full, data), run_steps(other, data), strict=True):  # what the recording draws as waiting
        mine, theirs = capability(full, HoldsAnchors).anchors(), capability(other, HoldsAnchors).anchors()
        assert mine.keys() == theirs.keys()
        assert all(np.allclose(np.r_[mine[j]], np.r_[theirs[j]], rtol=1e-9, atol=1e-12) for j in mine)
        waited += len(mine)
    assert waited > 0 and len(full.landmark_ids) >= 20 and other.landmark_ids == full.landmark_ids
    assert np.abs(other.x - full.x).max() <= 1e-9 * np.abs(full.x).max()
    assert np.abs(other.P - full.P).max() <= 1e-9 * np.abs(full.P).max()


def test_a_point_is_determined_by_its_spread_from_the_robot_not_by_the_robots_own():
    """P_ll|p = P_ll - P_lp P_pp^-1 P_pl: a point held rigidly by an uncertain robot is known from
    it; the same spread independent of the robot is not (SPREAD of its 10 m distance: 0.3 m)."""
    pose = PoseBelief(np.array([0.0, 0.0, 0.0]), np.diag([0.5, 0.5, 0.2]) ** 2)
    l = np.array([10.0, 0.0])
    L = np.array([[1.0, 0.0, -l[1]], [0.0, 1.0, l[0]]])  # a point rigid with the pose: [I, J (l - t)]
    rigid = L @ pose.cov @ L.T
    assert np.sqrt(np.linalg.eigvalsh(rigid)[-1]) > 1.0  # 2 m along y: far beyond 3% of 10 m
    assert Anchors.determined(l, rigid + np.eye(2) * 0.2**2, L @ pose.cov, pose)
    assert not Anchors.determined(l, rigid + np.eye(2) * 0.4**2, L @ pose.cov, pose)
    assert not Anchors.determined(l, rigid, np.zeros((2, 3)), pose)  # as uncertain, but not with the robot


@pytest.mark.parametrize("form", ["full", "compressed"])
def test_landmarks_not_yet_placed_count_against_the_bound_and_are_forgotten_too(form):
    """An anchor takes a landmark's room in the state; --max-landmarks once saw points only, so a
    bearing-only run whose landmarks wait (a short sensor, seen from few places) grew P without
    bound. Forgotten anchors had no place: counted, not drawn as forgotten landmarks."""
    small = Sigmas(0.05, 0.02, 0.01)
    data = Scenario("random", landmarks=200, steps=80, sensor=Sensor(8.0, bearing_only=True), sigmas=small).run().dataset()
    bound = 20
    engine = filter_for(data, FilterConfig(sigmas=small, form=form, forgetting=Forgetting(most=bound)))
    for step in run_steps(engine, data):
        held = len(engine.landmark_ids) + len(capability(engine, HoldsAnchors).anchors())
        if isinstance(step, UpdateStep):
            assert held <= bound
            assert all(j in engine.forgotten for j in step.forgotten)  # points only, each with where it was
    assert engine.unplaced_forgotten and engine.forgotten  # (one may be both: forgotten waiting, seen again, placed, forgotten)
    said = f"slamviz: {len(engine.unplaced_forgotten)} landmarks were forgotten before they were placed"
    assert any(note.startswith(said) for note in run_notes(engine))
    free = run(filter_for(data, FilterConfig(sigmas=small, form=form)), data)  # what the bound saves
    assert len(free.landmark_ids) + len(capability(free, HoldsAnchors).anchors()) > 5 * bound
    assert not any("forgotten" in note for note in run_notes(free))


def test_an_empty_map_is_called_dead_reckoning_only_when_nothing_was_placed():
    """A bound that forgot every placed landmark leaves an empty map that was not dead reckoning
    (a hostile try: bearing-only with --max-landmarks 20 said it was)."""
    from slamviz.sinks.console import unplaced_summary

    never = unplaced_summary({4: 1, 7: 2}, mapped=0)
    forgot = unplaced_summary({4: 1, 7: 2}, mapped=0, forgotten=16)
    assert "none is in the map, so the pose is dead reckoning" in never
    assert "none is in the map at the end: the 16 placed were forgotten" in forgot and "dead reckoning" not in forgot
    assert "the 1 placed was forgotten" in unplaced_summary({4: 1}, mapped=0, forgotten=1)
    assert "3 are in the map" in unplaced_summary({4: 1}, mapped=3, forgotten=16)
