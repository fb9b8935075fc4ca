"""Step-by-step narration and ``play --substeps``, read back from the recording."""

from __future__ import annotations

import re

import numpy as np
import pytest
import rrd
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, slamviz
from rerun.chunk import RrdReader

from slamviz.core.filters import EkfSlam, FilterConfig, filter_for
from slamviz.core.run import run_steps
from slamviz.dataset import load


@pytest.fixture(scope="module")
def substeps(tmp_path_factory):
    out = tmp_path_factory.mktemp("sub") / "sub.rrd"
    result = slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--substeps", "--save", str(out))
    assert result.returncode == 0, result.stderr
    return out


def substep_rows(path, entity):
    """(step or None, substep, row) of every row of ``entity`` on the substep timeline."""
    rows = []
    for chunk in RrdReader(str(path)).stream().filter(content=entity):
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "substep" not in names:
            continue
        steps = batch.column("step").to_pylist() if "step" in names else [None] * chunk.num_rows
        subs = batch.column("substep").to_pylist()
        for i in range(chunk.num_rows):
            rows.append((steps[i], subs[i], {n: batch.column(n)[i].as_py() for n in names if ":" in n}))
    return rows


def test_each_landmark_correction_is_a_substep_and_the_last_equals_the_update(substeps):
    data = load(BUNDLED_DATA)
    engine = EkfSlam()
    kinds = [step.kind for step in run_steps(engine, data)]
    rows = substep_rows(substeps, "world/robot/covariance/updated")
    corrections = [(sub, row) for step, sub, row in rows if step is None]
    updates = {step: (sub, row) for step, sub, row in rows if step is not None}
    assert len(corrections) == 6 * kinds.count("update")  # one tick per landmark
    by_tick = dict(corrections)
    for step, (sub, row) in updates.items():
        if kinds[step] != "update":
            continue
        # The update is recorded at the tick of its last correction, with the same ellipse.
        np.testing.assert_array_equal(rrd.strips(by_tick[sub])[0], rrd.strips(row)[0])
        # ... and its six corrections are the six ticks up to it, one landmark each.
        assert all(tick in by_tick for tick in range(sub - 5, sub + 1))


def test_narration_explains_each_step_with_its_numbers(substeps):
    data = load(BUNDLED_DATA)
    engine = EkfSlam()
    steps = list(run_steps(engine, data))
    texts = {s: r["TextDocument:text"][0] for s, r in rrd.rows(substeps, "narration") if s is not None}
    assert sorted(texts) == list(range(len(steps)))
    predict, update = steps[1], steps[2]
    assert f"drive {predict.record.d:.3f} m" in texts[1] and "uncertainty only grows" in texts[1]
    sigma_after = np.sqrt(np.diag(predict.posterior.cov))
    assert f"y {sigma_after[1]:.3f} m" in texts[1]
    for inn in update.innovations:
        line = next(l for l in texts[2].splitlines() if l.startswith(f"- **L{inn.landmark}**"))
        assert f"bearing {np.degrees(inn.nu[0]):+.2f} deg" in line and f"range {inn.nu[1]:+.3f} m" in line
        assert f"NIS {inn.nis:.2f}" in line
    assert re.search(r"New strong correlations \(\|rho\| >= 0.5\): \S+", texts[2])


def test_substeps_need_the_sequential_mode(tmp_path):
    result = slamviz("play", str(BUNDLED_DATA), "--substeps", "--update", "batch", "--save", str(tmp_path / "x.rrd"))
    assert result.returncode == 2 and "--substeps" in result.stderr


def test_sequential_narration_chains_each_landmarks_sigma_from_the_correction_before_it(substeps):
    """In sequential mode a landmark's 'before' is its block after the previous landmark's
    correction, not before the update: earlier corrections shrink later landmarks too (from the
    second update on, once the landmarks are correlated with the pose)."""
    data = load(BUNDLED_DATA)
    engine = EkfSlam()
    after = []

    def note(innovations):
        after.append(dict(zip(engine.landmark_ids, engine.landmark_covariances())))

    steps = list(run_steps(engine, data, note))[:5]
    update = steps[4]
    first_of_update = 6  # the second update's corrections follow the first update's six
    second = update.innovations[1]
    chained = np.sqrt(np.diagonal(after[first_of_update][second.landmark]))
    texts = {s: r["TextDocument:text"][0] for s, r in rrd.rows(substeps, "narration") if s is not None}
    line = next(l for l in texts[4].splitlines() if l.startswith(f"- **L{second.landmark}**"))
    assert f"L{second.landmark} sigma (x, y) ({chained[0]:.4f}, {chained[1]:.4f}) ->" in line
    unchained = np.sqrt(np.diagonal(after[first_of_update - 1][second.landmark]))
    assert f"({unchained[0]:.4f}, {unchained[1]:.4f}) ->" not in line  # the figure the bug gave


def test_each_correction_shows_what_the_filter_holds_after_it(substeps):
    """At each substep: rays from the pose as corrected so far to every point measured so far in
    the update, and P drawn as it is after the correction (not frozen at the step's)."""
    data = load(BUNDLED_DATA)
    engine = EkfSlam()
    holds = []  # (pose, P) after each correction, from the engine itself
    updates = [r for r in data.records if hasattr(r, "landmark_ids")]
    engine.initialise(data.first)
    for record in data.records:
        if hasattr(record, "landmark_ids"):
            engine.update(record, lambda done: holds.append((done.innovations[-1].posterior.mean.copy(), engine.P.copy())))
        else:
            engine.predict(record)
    rays = [(sub, row) for step, sub, row in substep_rows(substeps, "world/measurements") if step is None]
    assert len(rays) == len(holds) == 6 * len(updates)
    for k, (sub, row) in enumerate(rays):
        strips = rrd.strips(row)
        assert len(strips) == k % 6 + 1  # the points measured so far in this update
        np.testing.assert_allclose([s[0] for s in strips], np.broadcast_to(holds[k][0][:2], (len(strips), 2)), atol=1e-5)
    P_rows = [rrd.tensor(row) for step, sub, row in substep_rows(substeps, "covariance/P") if step is None]
    assert len(P_rows) == len(holds)
    for (_, P), logged in zip(holds, P_rows):
        np.testing.assert_allclose(logged, P, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("jacobians, said", [
    ("first-estimate", "H at the first estimates"),
    ("observability-constrained", "H at the latest estimate, projected to see no shift or turn of the whole world"),
])
def test_each_correction_says_where_its_jacobian_was_evaluated(tmp_path, jacobians, said):
    """The numbers named are the filter's own: each landmark where step 0 placed it, the pose as
    the predict of step 3 left it (read from the run's steps, not from the linearisation points);
    the plain EKF's narration names none."""
    log, out, plain = tmp_path / "loop.log", tmp_path / "j.rrd", tmp_path / "plain.rrd"
    assert slamviz("simulate", "loop", "--steps", "6", "--landmarks", "4", "--format", "log", "-o", str(log)).returncode == 0
    assert slamviz("play", str(log), "--jacobians", jacobians, "--save", str(out)).returncode == 0
    assert slamviz("play", str(log), "--save", str(plain)).returncode == 0
    data = load(str(log))
    config = FilterConfig(jacobians=jacobians, init_cross_cov="exact")  # the command line's default with these Jacobians
    placing = filter_for(data, config)
    placing.initialise(data.first)
    predicted = list(run_steps(filter_for(data, config), data))[3].posterior.mean
    pose = f"the pose as predicted ({predicted[0]:.2f}, {predicted[1]:.2f}, {np.degrees(predicted[2]):.1f} deg)"

    def step_4(path):
        return {s: r["TextDocument:text"][0] for s, r in rrd.rows(path, "narration") if s is not None}[4]

    text = step_4(out)
    assert said in text
    for j, (lx, ly) in enumerate(placing.landmark_means()):
        assert f"{pose} and L{j} as placed ({lx:.2f}, {ly:.2f})" in text
    assert "H at" not in step_4(plain)
