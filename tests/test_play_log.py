"""``play`` on a simulated log: landmarks first seen late, true and dead-reckoned paths, NEES."""

from __future__ import annotations

import numpy as np
import pytest
import rrd
from conftest import slamviz
from test_play import is_green, is_red

from slamviz.core.consistency import pose_nees
from slamviz.core.filters import EkfSlam
from slamviz.core.run import run_steps
from slamviz.core.stats import band
from slamviz.dataset import load


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("log")
    log, out = folder / "loop.log", folder / "loop.rrd"
    made = slamviz("simulate", "loop", "--range", "6", "--fov", "120", "--format", "log", "--seed", "2",
                   "--start-sigmas", "0.02,0.02,0.1", "-o", str(log))
    assert made.returncode == 0, made.stderr
    played = slamviz("play", str(log), "--save", str(out))
    assert played.returncode == 0, played.stderr
    return load(log), out


def test_a_landmark_seen_late_is_red_when_initialised_then_green(run):
    data, out = run
    engine = EkfSlam()
    states = [(step, engine.landmark_ids) for step in run_steps(engine, data)]
    late = [(i, step.initialised[0]) for i, (step, _) in enumerate(states) if getattr(step, "initialised", ())]
    index, landmark = next((i, j) for i, j in late if i > 20)
    rows = dict(rrd.rows(out, "world/landmarks/covariance/current"))
    def colour_at(step):
        ids = states[step][1]
        return rrd.rgba(rows[step]["LineStrips2D:colors"][ids.index(landmark)])
    assert is_red(colour_at(index))
    seen_again = next(
        i for i in range(index + 1, len(states))
        if states[i][0].kind == "update" and landmark in [n.landmark for n in states[i][0].innovations]
    )
    assert is_green(colour_at(seen_again))
    assert all(is_red(colour_at(i)) for i in rows if index <= i < seen_again)


def test_true_path_dead_reckoning_and_nees_are_recorded(run):
    data, out = run
    static = rrd.static_entities(out)
    assert {"/world/robot/truth/trajectory", "/world/robot/dead_reckoning", "/world/landmarks/truth"} <= static
    ((_, truth_row),) = rrd.rows(out, "world/robot/truth/trajectory")
    np.testing.assert_allclose(rrd.strips(truth_row)[0], data.truth.poses[:, :2], atol=1e-5)
    engine = EkfSlam()
    expected = []
    for i, step in enumerate(run_steps(engine, data)):
        belief = step.pose if step.kind == "init" else step.posterior
        expected.append(pose_nees(belief, data.truth.poses[i]))
    nees = [r["Scalars:scalars"][0] for s, r in rrd.rows(out, "metrics/nees") if s is not None]
    np.testing.assert_allclose(nees, np.array(expected) / 3, rtol=1e-6)  # per degree of freedom
    bands = [r["Scalars:scalars"] for s, r in rrd.rows(out, "metrics/nees/band") if s is not None]
    np.testing.assert_allclose(bands[0], np.array(band(3)) / 3)
    error_x = [r["Scalars:scalars"] for s, r in rrd.rows(out, "metrics/error/x") if s is not None]
    assert len(error_x) == len(expected) and all(e[1] == -e[2] > 0 for e in error_x)


def test_where_the_dof_vary_the_nis_is_drawn_at_two_dof_inside_one_band(run):
    """Victoria Park's band jumped with each step's dof, a fence. Where the landmarks seen vary,
    each NIS is drawn as the 2-dof NIS of its tail probability: -ln P(chi2(dof) > NIS), checked
    against scipy, in one band, with the series named so."""
    from scipy.stats import chi2

    data, out = run
    steps = {i: step for i, step in enumerate(run_steps(EkfSlam(), data)) if step.kind == "update" and step.dof}
    assert len({step.dof for step in steps.values()}) > 1
    nis = {s: r["Scalars:scalars"][0] for s, r in rrd.rows(out, "metrics/nis") if s is not None}
    bands = {s: tuple(r["Scalars:scalars"]) for s, r in rrd.rows(out, "metrics/nis/band") if s is not None}
    assert nis.keys() == bands.keys() == steps.keys()
    expected = [-chi2.logsf(step.nis, step.dof) for step in steps.values()]
    np.testing.assert_allclose([nis[i] for i in steps], expected, rtol=1e-9)
    two = [step for step in steps.values() if step.dof == 2]
    assert two and all(np.isclose(nis[i], s.nis / 2) for i, s in steps.items() if s.dof == 2)  # itself at 2 dof
    (only,) = set(bands.values())
    np.testing.assert_allclose(only, [chi2.ppf(0.025, 2) / 2, chi2.ppf(0.975, 2) / 2])
    (names,) = [row["SeriesLines:names"] for step, row in rrd.rows(out, "metrics/nis") if step is None]
    assert "2-dof NIS of the same tail probability" in names[0]


def test_the_course_keeps_its_nis_per_dof_and_its_own_band():
    """Every course update sees the 6 landmarks again: one dof throughout, nothing mapped."""
    from conftest import BUNDLED_DATA

    from slamviz.core.filters import FilterConfig
    from slamviz.core.models import models_for
    from slamviz.sinks.rerun.metrics import dofs_vary

    data, config = load(BUNDLED_DATA), FilterConfig()
    assert not dofs_vary(data, models_for(data, config.sigmas), config)


def test_truth_crosses_stay_apart_in_a_dense_world(tmp_path):
    """2000 trees 5 m apart got 4 m arms (1.2% of a 350 m span): one gold lattice over the map."""
    import rrd
    from conftest import slamviz

    data, out = tmp_path / "city.log", tmp_path / "city.rrd"
    assert slamviz("simulate", "city", "--landmarks", "400", "--steps", "20", "--format", "log", "-o", str(data)).returncode == 0
    assert slamviz("play", str(data), "--save", str(out)).returncode == 0
    (_, row), = [r for r in rrd.rows(out, "/world/landmarks/truth/cross")]
    strokes = np.array(rrd.strips(row))
    arms = np.linalg.norm(strokes[:, 1] - strokes[:, 0], axis=1) / 2
    (_, truth), = rrd.rows(out, "/world/landmarks/truth")
    points = np.array(truth["Points2D:positions"])
    nearest = np.sort(np.linalg.norm(points[:, None] - points[None], axis=2), axis=1)[:, 1]
    assert arms.max() <= 0.3 * np.median(nearest) * (1 + 1e-5)  # (the recording holds float32)
