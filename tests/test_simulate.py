"""The generator that makes data/data.txt: deterministic, and true to the models."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from conftest import BUNDLED_DATA, BUNDLED_TRUTH
from slamviz.dataset import Control, Dataset, parse_course, parse_truth
from slamviz.engine import EkfSlam, FilterConfig, Sigmas
from slamviz.models import measure, wrap
from slamviz.runner import run
from slamviz.simulate import COURSE_LANDMARKS, course_controls, simulate_course


def test_bundled_data_is_what_the_documented_command_writes(tmp_path):
    out, truth = tmp_path / "data.txt", tmp_path / "truth.txt"
    result = subprocess.run(
        [sys.executable, "-m", "slamviz", "simulate", "course", "-o", str(out), "--truth-out", str(truth)],
        capture_output=True, text=True,
    )
    assert result.returncode == 0, result.stderr
    assert out.read_bytes() == BUNDLED_DATA.read_bytes()
    assert truth.read_bytes() == BUNDLED_TRUTH.read_bytes()


def test_course_scenario_shape():
    data = parse_course(BUNDLED_DATA)
    assert data.k == 6
    controls = [(r.d, r.alpha) for r in data.records if isinstance(r, Control)]
    assert controls == course_controls() and len(controls) == 29
    assert controls[:5] == [(3.0, 0.0)] * 4 + [(1.0, np.pi / 3)]
    kinds = [isinstance(r, Control) for r in data.records]
    assert kinds == [True, False] * 29  # a measurement after every control
    np.testing.assert_array_equal(parse_truth(str(BUNDLED_TRUTH), 6), COURSE_LANDMARKS)


def test_measurements_are_the_model_of_the_truth_plus_the_seeded_noise():
    sim = simulate_course(seed=4)
    again = simulate_course(seed=4)
    noiseless = simulate_course(Sigmas(0.0, 0.0, 0.0, 0.0, 0.0), seed=4)
    records = (sim.first, *sim.records)
    measurements = [r for r in records if not isinstance(r, Control)]
    for pose, m in zip(sim.true_poses, measurements):
        expected = np.array([measure(pose, l) for l in sim.landmarks])
        residual = m.z - expected
        residual[:, 0] = wrap(residual[:, 0])
        # The residual is the sensor noise: of the size of sigma_beta and sigma_r, never zero.
        assert np.all(np.abs(residual[:, 0]) < 5 * 0.01) and np.all(np.abs(residual[:, 1]) < 5 * 0.08)
        assert np.all(residual != 0)
    for a, b in zip(records, (again.first, *again.records)):
        np.testing.assert_array_equal(getattr(a, "z", 0), getattr(b, "z", 0))
    np.testing.assert_array_equal(noiseless.true_poses[1], [3.0, 0.0, 0.0])
    assert not np.array_equal(sim.true_poses, noiseless.true_poses)


def test_noise_free_run_through_the_filter_recovers_the_truth():
    tiny = Sigmas(0.0, 0.0, 0.0, 0.0, 0.0)
    sim = simulate_course(tiny, seed=1)
    for update in ("sequential", "batch"):
        engine = EkfSlam(FilterConfig(update=update))
        run(engine, Dataset("sim", 6, sim.first, sim.records))
        np.testing.assert_allclose(engine.landmark_means(), sim.landmarks, atol=1e-9)
        np.testing.assert_allclose(engine.x[:3], sim.true_poses[-1], atol=1e-9)
