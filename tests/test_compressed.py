"""The compressed EKF equals the full one (x and P to 1e-9 relative) on every format, in both update
modes, through many region changes; forgetting is the exact marginal and keeps the state bounded."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import BUNDLED_DATA

from slamviz.core.filters import EkfSlam, FilterConfig, Forgetting, Region, filter_for
from slamviz.core.filters.compressed import CompressedEkf
from slamviz.core.models import family_of, models_for
from slamviz.core.models.course import Sigmas
from slamviz.core.records import measurement
from slamviz.core.run import run, run_steps
from slamviz.dataset import load
from slamviz.dataset.simulate import Scenario, Sensor
from slamviz.errors import SlamvizError
from slamviz.sinks.rerun import style

SMALL = Sigmas(0.05, 0.02, 0.01)


def simulated(scenario: str, **kw):
    return Scenario(scenario, sigmas=SMALL, **kw).run().dataset()


def cases():
    """(name, dataset loader, region): each with regions small enough to change many times."""
    return [
        pytest.param(lambda: load(BUNDLED_DATA), Region(5.0, 2.0), id="course"),
        pytest.param(lambda: simulated("loop", landmarks=60, steps=100, sensor=Sensor(6.0, np.pi)), Region(6.0, 2.0), id="log-loop"),
        pytest.param(lambda: simulated("city", landmarks=300, steps=300, sensor=Sensor(10.0)), Region(20.0, 9.0), id="log-city"),
        pytest.param(lambda: simulated("loop", landmarks=60, steps=100, sensor=Sensor(15.0, bearing_only=True)),
                     Region(6.0, 2.0), id="log-loop-bearing-only"),  # anchors stay in A; a point's rows follow in Phi
        pytest.param(lambda: load("victoria-park-1k"), Region(30.0, 9.0), id="g2o-victoria-park-1k"),
        pytest.param(lambda: load("victoria-park"), Region(30.0, 9.0), id="isam-victoria-park"),
    ]


def same_as_full(data, region, update, jacobians="current"):
    family = family_of(data)
    config = FilterConfig(sigmas=SMALL if family.name in ("course", "bearing-only") else Sigmas(), update=update,
                          initial_pose_sigmas=family.pose_sigmas, region=region, jacobians=jacobians)
    models = models_for(data, config.sigmas)
    full = run(EkfSlam(config, models), data)
    compressed = run(CompressedEkf(config, models), data)
    return full, compressed


@pytest.mark.parametrize("update", ["sequential", "batch"])
@pytest.mark.parametrize(("load_data", "region"), cases())
def test_compressed_equals_full(load_data, region, update):
    compressed_equals_full(load_data, region, update, "current")


@pytest.mark.parametrize("jacobians", ["first-estimate", "observability-constrained"])
@pytest.mark.parametrize(("load_data", "region"), [c for c in cases() if c.id in ("log-loop", "g2o-victoria-park-1k")])
def test_compressed_equals_full_with_the_consistent_jacobians(load_data, region, jacobians):
    """The first estimates live in one object every A shares, and Phi's pose rows take the G the
    choice made: the compressed form is still the full EKF's arithmetic."""
    compressed_equals_full(load_data, region, "sequential", jacobians)


def compressed_equals_full(load_data, region, update, jacobians):
    try:
        data = load_data()
    except SlamvizError:
        pytest.skip("needs gtsam's datasets (pip install 'slamviz[datasets]')")
    full, compressed = same_as_full(data, region, update, jacobians)
    assert len(compressed.updates) >= 5  # the region changed many times
    assert compressed.landmark_ids == full.landmark_ids and len(full.landmark_ids) >= 0.5 * len(data.truth.landmarks if data.truth else full.landmark_ids)
    scale = np.abs(full.P).max()
    assert np.abs(compressed.x - full.x).max() <= 1e-9 * np.abs(full.x).max()
    assert np.abs(compressed.P - full.P).max() <= 1e-9 * scale
    np.testing.assert_array_equal(compressed.P, compressed.P.T)


def test_the_public_P_by_blocks_is_the_gathered_one(monkeypatch):
    """P in the public order, copied block by block over the runs of internal entries, is the
    fancy gather of the internal P (the path taken when the runs are many), entry for entry."""
    import slamviz.core.filters.partition as partition

    data = simulated("loop", landmarks=60, steps=100, sensor=Sensor(6.0, np.pi))
    _, compressed = same_as_full(data, Region(6.0, 2.0), "sequential")
    idx = compressed._state_index()
    assert np.count_nonzero(np.diff(idx) != 1) >= 5  # many runs, A's landmarks among B's
    by_blocks = compressed.P.copy()
    monkeypatch.setattr(partition, "MANY_RUNS", 0)
    np.testing.assert_array_equal(compressed.P, by_blocks)
    np.testing.assert_array_equal(by_blocks, compressed._parts().whole()[np.ix_(idx, idx)])


LOOP_CONFIG = FilterConfig(sigmas=SMALL, region=Region(6.0, 2.0))


def lock_step(*filters):
    """A 60-landmark loop run through ``filters`` side by side: (index, record) after each has taken it."""
    data = simulated("loop", landmarks=60, steps=100, sensor=Sensor(6.0, np.pi))
    for f in filters:
        f.initialise(data.first)
    for i, record in enumerate(data.records):
        for f in filters:
            (f.update if hasattr(record, "landmark_ids") else f.predict)(record)
        yield i, record


def test_landmarks_added_right_after_a_global_update_reach_b():
    """A reader's global update, then a measurement of new landmarks alone (no motion between):
    Phi's new rows are all that is pending, and the next global update carries them to P_AB."""
    full, compressed = EkfSlam(LOOP_CONFIG), CompressedEkf(LOOP_CONFIG)
    added = 0
    for i, record in lock_step(full, compressed):
        if hasattr(record, "landmark_ids") and i % 20 < 2 and compressed.b_ids:
            compressed.P  # a reader: the global update, nothing pending after it
            new = measurement((1000 + added, 1001 + added), np.array([[0.3, 2.0], [-0.4, 3.0]]), 0)
            full.update(new), compressed.update(new)
            np.testing.assert_allclose(compressed.P, full.P, rtol=0, atol=1e-9 * np.abs(full.P).max())
            added += 2
    assert added >= 4 and len(compressed.updates) >= 5
    assert compressed.landmark_ids == full.landmark_ids
    np.testing.assert_allclose(compressed.P, full.P, rtol=0, atol=1e-9 * np.abs(full.P).max())


def test_b_is_untouched_during_a_phase_and_exact_after_it():
    """Mid-run, before the global update, B's stored covariance is the phase start's; the global
    update then gives the full EKF's, and x is exact throughout."""
    full, compressed = EkfSlam(LOOP_CONFIG), CompressedEkf(LOOP_CONFIG)
    checked = 0
    for _, record in lock_step(full, compressed):
        if compressed._pending and compressed.b_ids:
            stale = compressed.P_BB.copy()
            np.testing.assert_allclose(compressed.x, full.x, rtol=0, atol=1e-9 * np.abs(full.x).max())
            P = compressed.P  # the global update
            assert not compressed._pending
            np.testing.assert_allclose(P, full.P, rtol=0, atol=1e-9 * np.abs(full.P).max())
            checked += not np.allclose(stale, compressed.P_BB)  # the update did change B
    assert checked >= 5


def test_forgetting_is_the_marginal():
    """Forgetting B landmarks (and an A one) in the compressed form gives the full EKF's P with
    those rows and columns deleted."""
    data = simulated("loop", landmarks=60, steps=60, sensor=Sensor(6.0, np.pi))
    full, compressed = same_as_full(data, Region(6.0, 2.0), "sequential")
    gone = [compressed.b_ids[0], compressed.b_ids[3], compressed.a_ids[0]]
    keep = [i for i, j in enumerate(full.landmark_ids) if j not in gone]
    idx = np.concatenate([np.arange(3), *(3 + 2 * i + np.arange(2) for i in keep)])
    compressed.forget(gone)
    assert compressed.landmark_ids == tuple(full.landmark_ids[i] for i in keep)
    np.testing.assert_allclose(compressed.P, full.P[np.ix_(idx, idx)], rtol=0, atol=1e-9 * np.abs(full.P).max())


def test_the_variances_kept_between_changes_of_b_are_the_ones_read_afresh():
    """``variances`` keeps P_BB's diagonal from one change of P_BB to the next: through phases,
    global updates (a read of P every 7th step), new regions and forgetting, what it returns is
    what it returns with nothing kept, and after a read of P, P's diagonal."""
    config = FilterConfig(sigmas=SMALL, form="compressed", region=Region(6.0, 2.0), forgetting=Forgetting(most=30))
    data = simulated("loop", landmarks=60, steps=100, sensor=Sensor(6.0, np.pi))
    engine = filter_for(data, config)
    compressed = engine.engine  # inside the forgetting layer
    assert isinstance(compressed, CompressedEkf)
    changes = set()
    for i, _ in enumerate(run_steps(engine, data)):
        kept = compressed.variances()
        compressed._b_variances = None
        np.testing.assert_array_equal(kept, compressed.variances())
        if i % 7 == 0:
            P = compressed.P
            np.testing.assert_array_equal(compressed.variances(), np.diagonal(P))
        changes.add((len(compressed.updates), len(compressed.landmark_ids)))
    assert len({u for u, _ in changes}) >= 5 and len({k for _, k in changes}) >= 5


@pytest.mark.parametrize("form", ["full", "compressed"])
def test_a_bound_on_the_landmarks_keeps_the_state_small(form):
    data = simulated("city", landmarks=800, steps=600, sensor=Sensor(10.0))
    config = FilterConfig(sigmas=SMALL, form=form, region=Region(20.0, 9.0), forgetting=Forgetting(most=60))
    f = filter_for(data, config)
    sizes = [len(f.landmark_ids) for _ in run_steps(f, data)]
    assert max(sizes) <= 60 + 20  # at most one update's new landmarks over the bound
    assert len(f.forgotten) > 100  # it did forget, and
    seen_again = [j for j in f.forgotten if j in f.landmark_ids]
    assert seen_again, "a forgotten landmark seen again is a new one, in the state again"


def test_the_recording_shows_the_region_global_updates_and_forgetting(tmp_path, capsys):
    import json

    import rrd
    from inprocess import run_cli

    data, out = tmp_path / "city.txt", tmp_path / "city.rrd"
    code, _, err = run_cli(capsys, "simulate", "city", "--landmarks", "300", "--steps", "150", "--range", "10",
                           "--format", "log", "-o", data, "--sim-sigma-x", "0.05", "--sim-sigma-y", "0.02",
                           "--sim-sigma-alpha", "0.01")
    assert code == 0, err
    options = ["--form", "compressed", "--region-radius", "20", "--max-landmarks", "60",
               "--sigma-x", "0.05", "--sigma-y", "0.02", "--sigma-alpha", "0.01"]
    code, _, err = run_cli(capsys, "play", data, "--save", out, *options)
    assert code == 0, err
    steps = len(load(data).records) + 1
    sizes = [row["Scalars:scalars"][0] for _, row in rrd.rows(out, "/metrics/scale/state_size")]
    assert len(sizes) == steps and max(sizes) <= 3 + 2 * (60 + 20)
    logs = [row["TextLog:text"][0] for _, row in rrd.rows(out, "/log")]
    left = [line for line in logs if "Global update (left the region)" in line]
    regions = [row for step, row in rrd.rows(out, "/world/region") if step is not None]
    assert len(left) >= 3 and len(regions) >= len(left)
    forgotten = sum(len(row["Points2D:positions"]) for _, row in rrd.rows(out, "/world/landmarks/forgotten"))
    said = sum(int(line.split("): ")[1].split(" landmarks")[0]) for line in logs if "Forgotten" in line)
    assert forgotten == said > 0
    # Section 3.3 in the picture: the region in a colour of its own (it was nearly the truth's gold),
    # each forgotten landmark a hollow ring (a dark hole drawn above a grey disc) named with its step.
    region = {rrd.rgba(c)[:3] for _, row in rrd.rows(out, "/world/region") for c in row.get("LineStrips2D:colors") or []}
    assert region and all(sum(abs(a - b) for a, b in zip(c, style.TRUTH)) > 150 for c in region)
    rings = [row for step, row in rrd.rows(out, "/world/landmarks/forgotten") if step is not None]
    holes = [row for step, row in rrd.rows(out, "/world/landmarks/forgotten/hole") if step is not None]
    assert [r["Points2D:positions"] for r in rings] == [h["Points2D:positions"] for h in holes]
    assert all(h["Points2D:draw_order"][0] > 30.0 for h in holes)  # above the ring (points draw at 30)
    steps = [step for step, _ in rrd.rows(out, "/world/landmarks/forgotten") if step is not None]
    assert all(label.endswith(f"forgotten at step {step}") for step, row in zip(steps, rings)
               for label in row["Points2D:labels"])
    # A predict that leaves the region ends a phase (a global update, a new region): the region's
    # estimates are drawn again at that step, not left as the last update showed them.
    estimated = {step for step, _ in rrd.rows(out, "/world/landmarks/estimates") if step is not None}
    records = load(data).records
    at_predicts = [s for s in (int(line.split(":")[0].split()[1]) for line in left) if not hasattr(records[s - 1], "z")]
    assert at_predicts and set(at_predicts) <= estimated
    code, stdout, _ = run_cli(capsys, "eval", data, "--json", *options)
    assert len(json.loads(stdout)["landmark_ids"]) <= 60 + 20


def test_a_sensor_reaching_beyond_the_region_keeps_what_it_observes_in_a():
    """Every landmark seen at every step, a region of 6 m: a B landmark observed brings a new
    region, and the A landmarks the same scan observes stay in A though beyond the radius (they
    went to B and were placed a second time, then the repartition after failed on the ids)."""
    data = Scenario("loop", landmarks=30, steps=60, sigmas=SMALL, start_sigmas=(0.02, 0.02, 0.02), seed=4).run(0).dataset()
    config = FilterConfig(sigmas=SMALL, initial_pose_sigmas=(0.02, 0.02, 0.02), region=Region(6.0, 2.0))
    full, compressed = run(EkfSlam(config), data), run(CompressedEkf(config), data)
    assert len(compressed.updates) >= 5 and compressed.landmark_ids == full.landmark_ids
    np.testing.assert_allclose(compressed.x, full.x, rtol=0, atol=1e-9 * np.abs(full.x).max())
    np.testing.assert_allclose(compressed.P, full.P, rtol=0, atol=1e-9 * np.abs(full.P).max())
