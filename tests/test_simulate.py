"""The simulator: deterministic, true to the models, and what its writers write parses back."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, assert_same_records, slamviz
from inprocess import one_line_error, run_cli

from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.models.course import Sigmas, measure
from slamviz.core.numerics import wrap
from slamviz.core.records import Control, Dataset, Measurement
from slamviz.core.run import run
from slamviz.dataset import format_course, format_log, load, parse_course, parse_truth
from slamviz.dataset import simulate as simulate_module
from slamviz.dataset.simulate import COURSE_LANDMARKS, Scenario, Sensor

NOISELESS = Sigmas(0.0, 0.0, 0.0, 0.0, 0.0)


def test_bundled_data_is_what_the_documented_command_writes(tmp_path):
    out, truth = tmp_path / "data.txt", tmp_path / "truth.txt"
    result = slamviz(
        "simulate", "course", "--seed", "16833", "-o", str(out), "--truth-out", str(truth)
    )
    assert result.returncode == 0, result.stderr
    assert out.read_bytes() == BUNDLED_DATA.read_bytes()
    assert truth.read_bytes() == BUNDLED_TRUTH.read_bytes()


def test_course_scenario_shape():
    data = parse_course(BUNDLED_DATA)
    assert data.k == 6
    controls = [(r.d, r.alpha) for r in data.records if isinstance(r, Control)]
    assert len(controls) == 29
    assert controls[:5] == [(3.0, 0.0)] * 4 + [(1.0, np.pi / 3)]
    assert controls[-4:] == [(3.0, 0.0)] * 4 and controls.count((1.0, np.pi / 3)) == 5
    assert [isinstance(r, Control) for r in data.records] == [True, False] * 29
    np.testing.assert_array_equal(parse_truth(str(BUNDLED_TRUTH), 6).positions(range(6)), COURSE_LANDMARKS)


@pytest.mark.parametrize("name", ["course", "loop", "random"])
def test_measurements_are_the_model_of_the_truth_plus_the_seeded_noise(name):
    """Same seed: the sensor residuals z - h(true pose, true landmark) scale exactly with the
    injected sigmas (the same standard normal draws), and vanish without noise."""
    base = Scenario(name, sigmas=Sigmas(sigma_beta=0.01, sigma_r=0.08), seed=5)
    runs = [dataclasses.replace(base, sigmas=dataclasses.replace(base.sigmas, sigma_beta=f * 0.01, sigma_r=f * 0.08)).run()
            for f in (1.0, 2.0, 0.0)]
    residuals = []
    for sim in runs:
        steps = (sim.first, *sim.records)
        rows = []
        for pose, record in zip(sim.truth.poses, steps):
            if isinstance(record, Control):
                continue
            for j, z in zip(record.landmark_ids, record.z):
                e = z - measure(pose, sim.truth.landmarks[j])
                rows.append([wrap(e[0]), e[1]])
        residuals.append(np.array(rows))
    one, two, zero = residuals
    np.testing.assert_allclose(two, 2 * one, atol=1e-12)
    np.testing.assert_allclose(zero, 0.0, atol=1e-12)
    normalised = one / [0.01, 0.08]
    assert abs(normalised.mean()) < 0.2 and 0.8 < normalised.std() < 1.2
    np.testing.assert_array_equal(runs[0].truth.poses, runs[2].truth.poses)  # motion draws unchanged


@pytest.mark.parametrize("name, sensor", [
    ("course", Sensor()), ("loop", Sensor(6.0, np.radians(120))), ("random", Sensor(8.0)),
])
def test_noise_free_runs_through_the_filter_recover_the_truth(name, sensor):
    sim = Scenario(name, sensor=sensor, sigmas=NOISELESS, seed=2).run()
    for update in ("sequential", "batch"):
        engine = EkfSlam(FilterConfig(update=update))
        run(engine, Dataset("sim", "log", len(sim.truth.landmarks), sim.first, sim.records, sim.truth))
        seen = engine.landmark_ids
        np.testing.assert_allclose(engine.landmark_means(), sim.truth.positions(seen), atol=1e-9)
        np.testing.assert_allclose(engine.x[:3], sim.truth.poses[-1], atol=1e-9)


def test_partial_observation_scenarios_see_landmarks_late():
    sim = Scenario("loop", sensor=Sensor(6.0, np.radians(120)), seed=2).run()
    first_seen = {}
    for step, record in enumerate((sim.first, *sim.records)):
        for j in getattr(record, "landmark_ids", ()):
            first_seen.setdefault(j, step)
    assert 0 < len(sim.first.landmark_ids) < len(sim.truth.landmarks)
    assert max(first_seen.values()) > 50


def test_log_writer_round_trips_through_the_parser(tmp_path):
    scenario = Scenario("random", sensor=Sensor(8.0), seed=9, start_sigmas=(0.02, 0.02, 0.1))
    sim = scenario.run()
    path = tmp_path / "run.log"
    path.write_text(format_log(sim.first, sim.records, sim.truth, scenario.settings()))
    data = load(path)
    assert data.format == "log" and data.settings == scenario.settings()
    assert_same_records((sim.first, *sim.records), (data.first, *data.records))
    np.testing.assert_array_equal(data.truth.poses, sim.truth.poses)
    assert data.truth.landmarks.keys() == sim.truth.landmarks.keys()
    for j, position in sim.truth.landmarks.items():
        np.testing.assert_array_equal(data.truth.landmarks[j], position)


def test_course_writer_round_trips_through_the_parser(tmp_path):
    sim = Scenario("loop", seed=3).run()
    path = tmp_path / "run.txt"
    path.write_text(format_course(sim.first, sim.records))
    data = load(path)
    assert data.format == "course" and data.k == 20
    assert_same_records((sim.first, *sim.records), (data.first, *data.records))


def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path):
    paths = [tmp_path / f"{i}.log" for i in range(3)]
    for path, seed in zip(paths, ("4", "4", "5")):
        args = ["simulate", "random", "--range", "9", "--format", "log", "--seed", seed, "-o", str(path)]
        assert slamviz(*args).returncode == 0
    assert paths[0].read_bytes() == paths[1].read_bytes() != paths[2].read_bytes()


def test_course_format_is_refused_when_a_landmark_goes_unseen(tmp_path):
    out = tmp_path / "x.txt"
    result = slamviz("simulate", "loop", "--range", "8", "--format", "course", "-o", str(out))
    assert result.returncode == 2 and not out.exists()
    assert result.stderr.startswith("slamviz: simulate: the course format needs every landmark measured")
    assert "use --format log" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_the_default_format_is_the_course_one_when_the_run_fits_it_else_the_log(tmp_path):
    every, some = tmp_path / "every.txt", tmp_path / "some.txt"
    assert slamviz("simulate", "loop", "-o", str(every)).returncode == 0
    assert slamviz("simulate", "loop", "--range", "8", "-o", str(some)).returncode == 0
    assert load(every).format == "course" and load(some).format == "log"


def test_the_city_sensor_sees_a_street_not_the_map(tmp_path):
    """``simulate city`` defaults to a 10 m sensor (the whole map at every update would be the
    course format and an O(n) measurement, not a city)."""
    out = tmp_path / "city.txt"
    assert slamviz("simulate", "city", "--landmarks", "400", "--steps", "50", "-o", str(out)).returncode == 0
    data = load(out)
    assert data.format == "log"
    for record in data.records:
        if hasattr(record, "landmark_ids"):
            assert 0 < len(record.landmark_ids) < 40
            assert (record.z[:, 1] <= 10.0 + 1.0).all()  # (bearing, range): ranges, with the sensor's noise


# -- every file simulate writes is one slamviz reads -----------------------------------------------

#: Range noise of metres against landmarks a few metres away: some noisy ranges come out negative.
#: (scenario, its command-line options, the same as a Scenario without the seed)
NEAR_ZERO = [
    ("course", ["--sim-sigma-r", "3"], Scenario("course", sigmas=Sigmas(sigma_r=3.0))),
    ("random", ["--landmarks", "60", "--steps", "30", "--sim-sigma-r", "1"],
     Scenario("random", 60, 30, sigmas=Sigmas(sigma_r=1.0))),
]


@pytest.mark.parametrize("fmt", ["course", "log"])
def test_every_file_simulate_writes_reads_back_as_the_simulation(tmp_path, capsys, monkeypatch, fmt):
    redrawn = []
    original = simulate_module.redraw_nonpositive

    def counting(true_r, noisy, sigma, redraw):
        redrawn.append(int(np.sum(~(noisy > 0))))
        return original(true_r, noisy, sigma, redraw)

    monkeypatch.setattr(simulate_module, "redraw_nonpositive", counting)
    for name, options, scenario in NEAR_ZERO:
        for seed in range(1, 13):
            out, truth = tmp_path / f"{name}{seed}.{fmt}", tmp_path / f"{name}{seed}.truth"
            args = ["simulate", name, "--seed", seed, "--format", fmt, "-o", out, "--truth-out", truth, *options]
            assert run_cli(capsys, *args)[0] == 0
            data = load(out, str(truth) if fmt == "course" else None)  # a DataError fails the test
            sim = dataclasses.replace(scenario, seed=seed).run()
            assert_same_records((sim.first, *sim.records), (data.first, *data.records))
            assert all(np.all(r.z[:, 1] > 0) for r in (data.first, *data.records) if isinstance(r, Measurement))
    assert sum(redrawn) > 20  # the seeds do draw ranges that are not positive, and those were redrawn


def test_only_the_ranges_that_are_not_positive_change(monkeypatch):
    """The redraw takes its own stream: every other number of the run is the draw it was before
    (what the simulator wrote before ranges were redrawn: the noise stream, unchanged)."""
    scenario = Scenario("course", sigmas=Sigmas(sigma_r=3.0), seed=5)
    fixed = scenario.run()
    monkeypatch.setattr(simulate_module, "redraw_nonpositive", lambda true_r, noisy, sigma, redraw: noisy)
    raw = scenario.run()
    np.testing.assert_array_equal(fixed.truth.poses, raw.truth.poses)
    changed = 0
    for a, b in zip((fixed.first, *fixed.records), (raw.first, *raw.records)):
        if isinstance(a, Control):
            assert (a.d, a.alpha) == (b.d, b.alpha)
            continue
        np.testing.assert_array_equal(a.z[:, 0], b.z[:, 0])
        kept = b.z[:, 1] > 0
        np.testing.assert_array_equal(a.z[kept, 1], b.z[kept, 1])
        assert np.all(a.z[~kept, 1] > 0)
        changed += int(np.sum(~kept))
    assert changed == 5  # seed 5 draws five ranges below zero (the file eval used to reject at line 3)


def test_redrawn_ranges_follow_the_noise_conditioned_on_a_positive_range():
    """r = 1 + 2 n, n ~ N(0, 1), kept where r > 0: the mean of a normal truncated at 0 is
    mu + sigma phi(a) / (1 - Phi(a)) with a = -mu / sigma."""
    rng = np.random.default_rng(0)
    noisy = 1.0 + 2.0 * rng.normal(size=200_000)
    r = simulate_module.redraw_nonpositive(np.ones_like(noisy), noisy, 2.0, np.random.default_rng(1))
    a = -0.5
    phi, Phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi), 0.5 * (1 + math.erf(a / math.sqrt(2)))
    assert np.all(r > 0) and r.mean() == pytest.approx(1.0 + 2.0 * phi / (1 - Phi), abs=0.02)


def test_a_landmark_at_the_sensor_is_not_seen():
    assert Sensor().visible(np.array([3.0, 6.0, 0.0]), np.array(COURSE_LANDMARKS)).tolist() == [False] + [True] * 5


def test_a_course_file_of_one_landmark_or_an_overflowing_run_is_refused(tmp_path, capsys):
    line = one_line_error(*run_cli(capsys, "simulate", "loop", "--landmarks", "1", "--format", "course", "-o", tmp_path / "a.txt"))
    assert "the course format needs at least 2 landmarks" in line and "use --format log" in line
    line = one_line_error(*run_cli(capsys, "simulate", "loop", "--sim-sigma-x", "1e308", "-o", tmp_path / "b.txt"))
    assert "sigma_x = 1e+308: its variance overflows in double precision" in line  # Sigmas refuses it
    assert list(tmp_path.iterdir()) == []
