"""Data association against independent derivations: brute force, the direct joint distance,
scipy's quantiles, hand-placed landmarks; the simulator's clutter and misses; known ids unchanged."""

from __future__ import annotations

import itertools
import json
import sys

import numpy as np
import pytest
import rrd
from conftest import BUNDLED_DATA, SHARED_DATA
from inprocess import one_line_error, run_cli
from scipy.stats import chi2

from slamviz.cli import main
from slamviz.core.association import AssociationConfig
from slamviz.core.association.decisions import judge
from slamviz.core.association.gating import chi2_gate, distances, predict_all, within_reach
from slamviz.core.association.jcbb import jcbb, joint_gates
from slamviz.core.association.nn import UNPAIRED, nearest_neighbour
from slamviz.core.filters import EkfSlam, FilterConfig, filter_for
from slamviz.core.models import family_of, models_for
from slamviz.core.models.course import RangeBearing, Sigmas
from slamviz.core.records import Measurement, measurement
from slamviz.core.run import run, run_steps
from slamviz.dataset import format_log, load
from slamviz.dataset.simulate import Scenario, Sensor
from slamviz.errors import SlamvizError

GATE = 0.99


def random_problem(rng: np.random.Generator, m: int, n: int):
    """A random scan against n landmarks: returns near some of them (others clutter), a P with
    pose uncertainty that correlates all landmarks, and everything JCBB takes."""
    n_state = 3 + 2 * n
    A = rng.normal(size=(n_state, n_state)) * 0.05
    P = A @ A.T + np.diag(np.r_[0.02, 0.02, 0.01, np.full(2 * n, 0.01)])
    pose = np.array([0.0, 0.0, 0.1])
    landmarks = np.c_[rng.uniform(2, 6, n), rng.uniform(-1.5, 1.5, n)]
    model = RangeBearing(np.diag([0.01, 0.05]) ** 2)
    prediction = predict_all(model, pose, landmarks, P[:3], np.stack([P[3 + 2 * j : 5 + 2 * j, 3 + 2 * j : 5 + 2 * j] for j in range(n)]))
    sources = rng.choice(n, size=m, replace=False) if m <= n else np.arange(m) % n
    z = prediction.z_hat[sources] + rng.normal(size=(m, 2)) * [0.03, 0.15]
    Q = np.broadcast_to(model.Q, (m, 2, 2)).copy()
    D2, nu = distances(model, z, Q, prediction)
    H = np.zeros((2 * n, n_state))
    for j in range(n):
        H[2 * j : 2 * j + 2, :3] = prediction.H_pose[j]
        H[2 * j : 2 * j + 2, 3 + 2 * j : 5 + 2 * j] = prediction.H_landmark[j]
    return D2, nu, Q, H @ P @ H.T


def joint_d2_direct(pairs, nu, Q, HPH) -> float:
    """nu_H^T C_H^-1 nu_H with C_H formed whole from the stacked H P H^T blocks plus blockdiag(Q)."""
    rows = np.array([2 * j + a for _, j in pairs for a in (0, 1)])
    C = HPH[np.ix_(rows, rows)].copy()
    for k, (i, _) in enumerate(pairs):
        C[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] += Q[i]
    v = np.concatenate([nu[i, j] for i, j in pairs])
    return float(v @ np.linalg.solve(C, v))


def brute_force(D2, nu, Q, HPH, gate):
    """Every injective assignment (each return to a landmark or none), kept when every pair is
    individually compatible and every prefix, in return order, is jointly compatible; the best has
    the most pairings, then the least joint D^2."""
    m, n = D2.shape
    ic = chi2.ppf(gate, 2)
    best, best_d2 = (), np.inf
    for choice in itertools.product(*[[None, *range(n)] for _ in range(m)]):
        pairs = [(i, j) for i, j in enumerate(choice) if j is not None]
        if len({j for _, j in pairs}) < len(pairs) or any(D2[i, j] >= ic for i, j in pairs):
            continue
        if any(joint_d2_direct(pairs[:k], nu, Q, HPH) >= chi2.ppf(gate, 2 * k) for k in range(1, len(pairs) + 1)):
            continue
        d2 = joint_d2_direct(pairs, nu, Q, HPH) if pairs else 0.0
        if len(pairs) > len(best) or (len(pairs) == len(best) and d2 < best_d2):
            best, best_d2 = tuple(pairs), d2
    return best, best_d2


@pytest.mark.parametrize("seed", range(12))
def test_jcbb_finds_the_brute_force_best_pairing(seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(2, 5)), int(rng.integers(2, 5))
    D2, nu, Q, HPH = random_problem(rng, m, n)
    search = jcbb(D2, nu, Q, np.arange(n), HPH, GATE, chi2.ppf(GATE, 2), budget=10**6)
    best, best_d2 = brute_force(D2, nu, Q, HPH, GATE)
    found = tuple((i, int(j)) for i, j in enumerate(search.pairing) if j != UNPAIRED)
    assert found == best
    assert search.joint_d2 == pytest.approx(best_d2, rel=1e-9, abs=1e-12)


def test_the_incremental_joint_distance_equals_the_direct_one():
    rng = np.random.default_rng(7)
    D2, nu, Q, HPH = random_problem(rng, 4, 4)
    search = jcbb(D2, nu, Q, np.arange(4), HPH, 0.999999, 1e9, budget=10**6)  # gates that pass everything
    pairs = [(i, int(j)) for i, j in enumerate(search.pairing) if j != UNPAIRED]
    assert len(pairs) == 4
    assert search.joint_d2 == pytest.approx(joint_d2_direct(pairs, nu, Q, HPH), rel=1e-10)


def test_the_node_budget_is_reported_when_spent():
    rng = np.random.default_rng(3)
    D2, nu, Q, HPH = random_problem(rng, 4, 4)
    search = jcbb(D2, nu, Q, np.arange(4), HPH, GATE, 1e9, budget=3)
    assert search.budget_spent and search.pairing is None and search.nodes == 3


def test_the_gates_are_scipys_chi_square_quantiles():
    for p in (0.5, 0.95, 0.99, 0.9999):
        assert chi2_gate(p, 2) == pytest.approx(chi2.ppf(p, 2), rel=1e-10)
    assert np.allclose(joint_gates(0.99, 6), chi2.ppf(0.99, 2 * np.arange(1, 7)), rtol=1e-10)


def test_the_gate_wraps_the_bearing_of_a_landmark_behind_the_robot():
    """A landmark straight behind: its predicted bearing is near +pi, the return's near -pi. The
    raw difference is 2 pi; wrapped, it is tiny, and the return pairs with it."""
    model = RangeBearing(np.diag([0.01, 0.08]) ** 2)
    pose = np.zeros(3)
    landmark = np.array([[-5.0, 0.001]])  # bearing +pi - 0.0002
    P = np.diag([0.01, 0.01, 0.001, 0.01, 0.01])
    prediction = predict_all(model, pose, landmark, P[:3], P[3:, 3:][None])
    z = np.array([[-np.pi + 0.0003, 5.0]])
    D2, _ = distances(model, z, np.broadcast_to(model.Q, (1, 2, 2)), prediction)
    assert D2[0, 0] < 1.0
    assert nearest_neighbour(D2, chi2_gate(0.99, 2))[0] == 0


@pytest.mark.parametrize("seed", range(6))
def test_the_index_keeps_every_landmark_a_gate_passes(seed):
    """within_reach against the dense D^2 of every pair: no landmark within the gate of some return
    is left out, landmarks straight behind the robot (bearings either side of +-pi) included, and
    of a 2000-landmark map only about those in the sensor's 10 m are kept."""
    rng = np.random.default_rng(seed)
    model = RangeBearing(np.diag([0.02, 0.1]) ** 2)
    n = 2000
    landmarks = rng.uniform(-100, 100, size=(n, 2))
    landmarks[:6] = np.c_[rng.uniform(-9, -3, 6), rng.normal(0, 0.05, 6)]  # straight behind
    P = np.diag(np.r_[0.05, 0.05, 0.01, rng.uniform(0.001, 0.3, 2 * n)])
    blocks = np.stack([P[3 + 2 * j : 5 + 2 * j, 3 + 2 * j : 5 + 2 * j] for j in range(n)])
    prediction = predict_all(model, np.zeros(3), landmarks, P[:3], blocks)
    seen = np.flatnonzero(prediction.z_hat[:, 1] < 10.0)
    z = prediction.z_hat[seen] + rng.normal(size=(len(seen), 2)) * [0.05, 0.3]
    z = np.vstack([z, rng.uniform([-np.pi, 0.5], [np.pi, 10.0], size=(5, 2))])  # clutter
    Q = np.broadcast_to(model.Q, (len(z), 2, 2)).copy()
    threshold = chi2_gate(0.999, 2)
    D2, _ = distances(model, z, Q, prediction)
    passing = set(np.flatnonzero((D2 <= threshold).any(axis=0)).tolist())
    kept = set(within_reach(model, z, Q, prediction, threshold).tolist())
    assert passing <= kept
    assert set(range(6)) <= kept
    assert len(kept) <= 2 * len(seen) + 20  # of 2000


def test_a_cluttered_run_decides_the_same_with_and_without_the_index(monkeypatch):
    sigmas = Sigmas(0.1, 0.05, 0.03)
    scenario = Scenario("grid", landmarks=60, steps=60, sensor=Sensor(8.0, np.pi, 0.9, 2.0), sigmas=sigmas, hide_ids=True)
    data = scenario.run().dataset()
    results = []
    for indexed in (True, False):
        if not indexed:
            monkeypatch.setattr("slamviz.core.filters.associating.within_reach",
                                lambda model, z, Q, prediction, threshold: np.arange(len(prediction.z_hat)))
        f = run(filter_for(data, FilterConfig(sigmas=sigmas, association=AssociationConfig("jcbb"))), data)
        results.append((f.x.copy(), f.P.copy(), dict(f.tally.verdicts), f.tally.nodes))
    (x1, P1, v1, n1), (x2, P2, v2, n2) = results
    assert v1 == v2
    assert n1 <= n2  # no search is counted for returns with no landmark in reach
    np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(P1, P2, rtol=0, atol=1e-9)


def test_nearest_neighbour_uses_each_landmark_once_nearest_first():
    D2 = np.array([[1.0, 4.0], [0.5, 8.0], [20.0, 30.0]])
    assert nearest_neighbour(D2, 9.21).tolist() == [1, 0, UNPAIRED]


def test_the_new_landmark_rule_at_its_thresholds():
    """One landmark at (5, 0) with a known innovation covariance; returns placed at D^2 just inside
    the pairing gate, between the gates, and just beyond the new-landmark gate."""
    config = FilterConfig(sigmas=Sigmas(sigma_beta=0.01, sigma_r=0.1), initial_pose_sigmas=(1e-9, 1e-9, 1e-9),
                          association=AssociationConfig("nn", gate=0.99, new_landmark_gate=0.9999))
    first = measurement(None, [[0.0, 5.0]], 1)
    decisions = []
    for target in (chi2.ppf(0.99, 2) * 0.99, chi2.ppf(0.99, 2) * 1.01, chi2.ppf(0.9999, 2) * 0.99, chi2.ppf(0.9999, 2) * 1.01):
        f = filter_for(_dataset(first), config)
        f.initialise(first)
        C_rr = f.P[3, 3] + 0.1**2  # range variance (the landmark lies along x) of the prediction: D^2 = dr^2 / C_rr along the range
        dr = np.sqrt(target * C_rr)
        step = f.update(measurement(None, [[0.0, 5.0 + dr]], 2))
        decisions.append(step.association.returns[0].decision)
    assert decisions == ["paired", "discarded", "discarded", "new"]


def _dataset(first: Measurement):
    from slamviz.core.records import Dataset

    return Dataset("t", "log", 0, first, ())


def test_verdicts_against_the_truth():
    assert judge("paired", 3, 3, {3}) == "correct"
    assert judge("paired", 4, 3, {3, 4}) == "wrong"
    assert judge("paired", 4, None, {4}) == "spurious"
    assert judge("new", None, 3, {3}) == "duplicate"
    assert judge("new", None, 3, set()) == "new"
    assert judge("discarded", None, 3, {3}) == "missed"
    assert judge("new", None, None, set()) == "clutter-new"


def test_clutter_and_misses_in_the_simulator_follow_their_rates():
    scenario = Scenario("grid", landmarks=100, steps=300, sensor=Sensor(8.0, np.pi, detection=0.8, clutter=1.5),
                        hide_ids=True)
    sim = scenario.run()
    records = (sim.first, *sim.records)
    scans = [r for r in records if isinstance(r, Measurement)]
    clutter = np.array([sum(s is None for s in r.sources) for r in scans])
    detected = sum(sum(s is not None for s in r.sources) for r in scans)
    landmarks = sim.truth.positions(sorted(sim.truth.landmarks))
    in_view = sum(
        int(Sensor(8.0, np.pi).visible(sim.truth.poses[k], landmarks).sum())
        for k, r in enumerate(records) if isinstance(r, Measurement)
    )
    assert clutter.mean() == pytest.approx(1.5, abs=4 * np.sqrt(1.5 / len(scans)))
    assert clutter.var() == pytest.approx(1.5, rel=0.25)  # Poisson: variance = mean
    assert detected / in_view == pytest.approx(0.8, abs=4 * np.sqrt(0.16 / in_view))
    assert all(not r.identified for r in scans)


def test_a_hidden_ids_log_parses_back_with_its_sources(tmp_path):
    scenario = Scenario("grid", landmarks=30, steps=20, sensor=Sensor(8.0, np.pi, 0.9, 1.0), hide_ids=True)
    sim = scenario.run()
    path = tmp_path / "scan.txt"
    path.write_text(format_log(sim.first, sim.records, sim.truth, scenario.settings()))
    data = load(path)
    assert not data.identified
    scans = [r for r in (data.first, *data.records) if isinstance(r, Measurement)]
    originals = [r for r in (sim.first, *sim.records) if isinstance(r, Measurement)]
    assert [r.sources for r in scans] == [r.sources for r in originals]
    assert all(np.array_equal(a.z, b.z) for a, b in zip(scans, originals))


def test_jcbb_maps_a_hidden_id_world_correctly():
    sigmas = Sigmas(0.1, 0.05, 0.03)
    scenario = Scenario("grid", landmarks=80, steps=80, sensor=Sensor(8.0, np.pi, 0.9, 1.0), sigmas=sigmas, hide_ids=True)
    data = scenario.run().dataset()
    f = run(filter_for(data, FilterConfig(sigmas=sigmas, association=AssociationConfig("jcbb", confirm=2))), data)
    assert f.tally.precision > 0.99 and f.tally.recall > 0.98
    often = sum(count >= 5 for count in f.tally.seen.values())  # seen often enough to be confirmed
    assert abs(f.confirmed - often) <= 0.05 * often


def datasets_with_ids() -> list:
    """The bundled data, the course files in ../shared/data and gtsam's named datasets, where present."""
    paths = [BUNDLED_DATA, *sorted(SHARED_DATA.glob("course_data*.txt"))]
    out = [pytest.param(p, id=p.name) for p in paths if p.exists()]
    return out + [pytest.param(name, id=name) for name in ("victoria-park", "victoria-park-1k", "city-trees-1k")]


@pytest.mark.parametrize("data", datasets_with_ids())
@pytest.mark.parametrize("update", ["sequential", "batch"])
def test_known_association_is_bit_identical_to_the_plain_engine(data, update):
    try:
        dataset = load(data)
    except SlamvizError:
        pytest.skip(f"{data} needs gtsam (pip install 'slamviz[datasets]')")
    sigmas = family_of(dataset).pose_sigmas
    plain = run(EkfSlam(FilterConfig(initial_pose_sigmas=sigmas, update=update), models_for(dataset, Sigmas())), dataset)
    for method in ("auto", "known"):
        config = FilterConfig(initial_pose_sigmas=sigmas, update=update, association=AssociationConfig(method))
        f = filter_for(dataset, config)
        assert type(f) is EkfSlam  # nothing in front of the engine
        run(f, dataset)
        assert np.array_equal(f.x, plain.x) and np.array_equal(f.P, plain.P)


def test_nn_and_jcbb_on_the_course_data_agree_with_its_ids():
    data = load(BUNDLED_DATA)
    for method in ("nn", "jcbb"):
        f = filter_for(data, FilterConfig(association=AssociationConfig(method)))
        steps = list(run_steps(f, data))
        assert f.tally.verdicts["correct"] == sum(len(s.record.landmark_ids) for s in steps[1:] if s.kind == "update")
        assert f.tally.precision == 1.0 and f.confirmed == 6


def test_forget_is_the_marginal():
    data = load(BUNDLED_DATA)
    f = run(EkfSlam(FilterConfig()), data)
    x, P, ids = f.x.copy(), f.P.copy(), f.landmark_ids
    f.forget([ids[1], ids[4]])
    keep = [0, 1, 2] + [3 + 2 * i + a for i in (0, 2, 3, 5) for a in (0, 1)]
    assert f.landmark_ids == (ids[0], ids[2], ids[3], ids[5])
    assert np.array_equal(f.x, x[keep]) and np.array_equal(f.P, P[np.ix_(keep, keep)])



SIM = ("--sim-sigma-x", "0.1", "--sim-sigma-y", "0.05", "--sim-sigma-alpha", "0.03")
FILTER = ("--sigma-x", "0.1", "--sigma-y", "0.05", "--sigma-alpha", "0.03")


@pytest.fixture(scope="module")
def scan_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("scans") / "scans.txt"
    assert main([
        "simulate", "grid", "--landmarks", "40", "--steps", "30", "--range", "8", "--fov", "180", "--clutter", "1",
        "--detection-prob", "0.9", "--hide-ids", "--format", "log", "-o", str(path), *SIM,
    ]) == 0
    return path


def test_play_records_each_scans_association(scan_log, tmp_path, capsys):
    out = tmp_path / "scan.rrd"
    code, said, err = run_cli(capsys, "play", scan_log, "--save", out, "--confirm", "2", *FILTER)
    assert code == 0, err
    assert "association jcbb" in said and "precision" in said
    returns = [(step, row) for step, row in rrd.rows(out, "/world/association/returns") if step is not None]
    data = load(scan_log)
    scans = {k: r for k, r in enumerate((data.first, *data.records)) if isinstance(r, Measurement)}
    assert {step for step, _ in returns} == set(scans)
    for step, row in returns:
        assert len(row["Points2D:positions"]) == len(scans[step].z)
        assert len(row["Points2D:labels"]) == len(scans[step].z)
    precision = [row["Scalars:scalars"][0] for _, row in rrd.rows(out, "/metrics/association/so_far/precision")]
    code, stdout, _ = run_cli(capsys, "eval", scan_log, "--json", "--confirm", "2", *FILTER)
    assert json.loads(stdout)["association"]["precision"] == pytest.approx(precision[-1])
    narration = [row["TextDocument:text"][0] for step, row in rrd.rows(out, "/narration") if step in scans]
    assert all("Association (jcbb)" in text and "- r0: D^2" in text for text in narration[1:])


def test_every_wrong_pairing_is_drawn_where_it_was_made(tmp_path, capsys):
    """With the course's motion noise nearest neighbour pairs wrongly; each wrong or clutter pairing
    is a line in world/association/mistakes."""
    data, out = tmp_path / "noisy.txt", tmp_path / "noisy.rrd"
    assert main(["simulate", "grid", "--landmarks", "40", "--steps", "30", "--range", "8", "--fov", "180", "--clutter", "2",
                 "--hide-ids", "--format", "log", "-o", str(data)]) == 0
    code, _, err = run_cli(capsys, "play", data, "--association", "nn", "--save", out)
    assert code == 0, err
    _, stdout, _ = run_cli(capsys, "eval", data, "--association", "nn", "--json")
    verdicts = json.loads(stdout)["association"]["verdicts"]
    lines = 0
    for _, row in rrd.rows(out, "/world/association/mistakes"):
        strips = np.array(row["LineStrips2D:strips"] or [], dtype=np.float64).reshape(-1, 2, 2)
        k = len(strips) // 3  # k pairing lines, then a cross of two strokes on each
        assert len(strips) == 3 * k
        middles, crosses = strips[:k].mean(axis=1), strips[k:].reshape(k, 2, 2, 2)  # (line, stroke, end, xy)
        np.testing.assert_allclose(crosses.mean(axis=2), np.stack([middles, middles], axis=1), atol=1e-4)
        lines += k
    assert lines == verdicts["wrong"] + verdicts["spurious"] > 0


def test_the_scan_view_follows_the_robot_through_the_run(scan_log, tmp_path, capsys):
    """Its origin, world/scan, sits at each scan's predicted pose (where the returns were placed
    from), y flipped as the world is; its window is the farthest return plus a quarter."""
    out = tmp_path / "scan.rrd"
    code, _, err = run_cli(capsys, "play", scan_log, "--save", out, *FILTER)
    assert code == 0, err
    data = load(scan_log)
    config = FilterConfig(sigmas=Sigmas(sigma_x=0.1, sigma_y=0.05, sigma_alpha=0.03))
    priors = {k: (step.prior if hasattr(step, "prior") else step.pose).mean  # the first scan's: the start
              for k, step in enumerate(run_steps(filter_for(data, config), data))
              if getattr(step, "association", None) is not None}
    frames = {step: row for step, row in rrd.rows(out, "/world/scan") if step is not None}
    assert set(frames) == set(priors) and len(frames) > 10
    for step, row in frames.items():
        np.testing.assert_allclose(row["Transform3D:translation"][0][:2], priors[step][:2], atol=1e-5)
        assert row["Transform3D:scale"][0] == [1.0, -1.0, 1.0]
    reach = 1.25 * max(float(r.z[:, 1].max()) for r in (data.first, *data.records) if isinstance(r, Measurement))
    bounds = rrd.view_bounds(out)["Scan (around the robot)"]
    np.testing.assert_allclose([bounds["x_range"], bounds["y_range"]], [[-reach, reach]] * 2, rtol=1e-6)
    assert rrd.blueprint_views(out)["Scan (around the robot)"] == "2D"


def test_a_run_with_the_datas_ids_has_no_scan_view(tmp_path, capsys):
    out = tmp_path / "known.rrd"
    code, _, err = run_cli(capsys, "play", BUNDLED_DATA, "--save", out)
    assert code == 0, err
    assert "Scan (around the robot)" not in rrd.blueprint_views(out) and "/world/scan" not in rrd.entities(out)


def test_the_association_palette_is_its_own():
    """No verdict is drawn in a course colour (each of those means something else in the same view)."""
    from slamviz.sinks.rerun import style
    from slamviz.sinks.rerun.association import COLORS

    course = {style.PREDICTED, style.UPDATED, style.NEW_LANDMARK, style.UPDATED_LANDMARK, style.TRUTH, style.ESTIMATE}
    assert not course & {tuple(color[:3]) for color in COLORS.values()}


def test_known_association_on_scans_is_one_clear_line(scan_log, capsys):
    one_line_error(*run_cli(capsys, "play", scan_log, "--association", "known", "--save", "/tmp/never.rrd"),
                   "no landmark ids", "--association known")


def test_clutter_needs_hidden_ids(tmp_path, capsys):
    one_line_error(*run_cli(capsys, "simulate", "grid", "--range", "8", "--clutter", "1", "--format", "log", "-o",
                            tmp_path / "x.txt"), "--hide-ids")


def test_a_sweep_sets_the_methods_side_by_side(scan_log, tmp_path, capsys):
    out = tmp_path / "sweep.rrd"
    code, stdout, err = run_cli(capsys, "sweep", scan_log, "--param", "association=nn,jcbb", "--param", "gate=0.95",
                                "--confirm", "2", "--json", "--save", out, "--workers", "1", *FILTER)
    assert code == 0, err
    runs = {run["name"]: run for run in json.loads(stdout)["runs"]}
    assert set(runs) == {"association=nn", "association=jcbb", "gate=0.95"}
    for name in runs:
        config = ["--association", name.split("=")[1]] if name.startswith("association") else ["--gate", "0.95"]
        code, alone, _ = run_cli(capsys, "eval", scan_log, "--json", "--confirm", "2", *config, *FILTER)
        assert runs[name]["association"] == json.loads(alone)["association"]
    table = next(row for _, row in rrd.rows(out, "/sweep/comparison"))["TextDocument:text"][0]
    assert "| precision | recall | map / true landmarks |" in table
    jcbb = runs["association=jcbb"]["association"]
    row = next(line for line in table.splitlines() if line.startswith("| association=jcbb"))
    assert f"| {jcbb['precision']:.4f} | {jcbb['recall']:.4f} | {jcbb['map_landmarks']} / {jcbb['true_landmarks_seen']} |" in row
    assert "/runs/association_jcbb/world/association/mistakes" in rrd.entities(out)


def test_sweep_refuses_an_unknown_method(capsys, tmp_path):
    one_line_error(*run_cli(capsys, "sweep", BUNDLED_DATA, "--param", "association=magic", "--save", tmp_path / "x.rrd"),
                   "association takes auto, known, nn, jcbb, not magic")


def test_a_spent_budget_falls_back_to_nn_and_says_so(scan_log, tmp_path, capsys):
    out = tmp_path / "budget.rrd"
    code, said, err = run_cli(capsys, "play", scan_log, "--jcbb-budget", "3", "--confirm", "2", "--save", out, *FILTER)
    assert code == 0, err
    assert "JCBB spent its node budget on" in said
    warnings = [row["TextLog:text"][0] for _, row in rrd.rows(out, "/log") if row["TextLog:level"] == ["WARN"]]
    _, stdout, _ = run_cli(capsys, "eval", scan_log, "--json", "--jcbb-budget", "3", "--confirm", "2", *FILTER)
    assert len(warnings) == json.loads(stdout)["association"]["budget_spent"] > 0
    _, nn, _ = run_cli(capsys, "eval", scan_log, "--json", "--association", "nn", "--confirm", "2", *FILTER)
    _, one, _ = run_cli(capsys, "eval", scan_log, "--json", "--jcbb-budget", "1", "--confirm", "2", *FILTER)
    one = json.loads(one)["association"]
    assert one["budget_spent"] == one["scans"] - 1  # a budget of one node: every scan after the first falls back
    assert one["verdicts"] == json.loads(nn)["association"]["verdicts"]


def write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text("slamviz-log 1\n" + text)
    return path


@pytest.mark.parametrize("method", ["nn", "jcbb"])
def test_a_second_return_at_a_landmark_paired_already_is_discarded(tmp_path, method):
    """Two identical returns of L0: one pairs with it; the other is within its gate too, so it
    must not start a landmark on top of it, though the second pass no longer offers L0."""
    data = load(write(tmp_path, "twice.txt", "scan 0.1 5 2.0 6\ncontrol 1 0\nscan 0.1 4 0.1 4 2.1 5.5\n"))
    f = filter_for(data, FilterConfig(association=AssociationConfig(method)))
    steps = list(run_steps(f, data))
    decisions = [(r.decision, r.landmark) for r in steps[-1].association.returns]
    assert sorted(decisions[:2], key=str) == [("discarded", None), ("paired", 0)]


def test_a_restarted_tentative_landmark_stands_for_the_return_it_restarted_from(tmp_path):
    """Scan 1 starts a tentative landmark from true landmark 0; scans 2-4 see landmark 1, 0.15 m
    away: the restart makes the map landmark landmark 1's, and later pairings are correct."""
    text = "landmark 0 5 0\nlandmark 1 5 0.15\nscan 0 5\nsources 0\n"
    text += "".join("control 0 0\nscan 0.03 5.002\nsources 1\n" for _ in range(3))
    data = load(write(tmp_path, "restart.txt", text))
    config = FilterConfig(sigmas=Sigmas(sigma_beta=0.01, sigma_r=0.05), association=AssociationConfig("jcbb", confirm=1))
    f = filter_for(data, config)
    verdicts = [r.verdict for s in run_steps(f, data) if s.association for r in s.association.returns]
    assert verdicts == ["new", "wrong", "correct", "correct"]
    assert f.origins == {0: 1}


def test_a_sweep_run_without_pairings_shows_n_a(tmp_path, capsys):
    data = write(tmp_path, "two.txt", "landmark 0 5 0\nobserve 0 0 5\ncontrol 1 0\nobserve 0 0.05 4.1\n")
    code, stdout, err = run_cli(capsys, "sweep", data, "--param", "gate=0.0001,0.99", "--association", "nn",
                                "--save", tmp_path / "s.rrd", "--workers", "1")
    assert code == 0, err
    row = next(line for line in stdout.splitlines() if line.startswith("| gate=0.0001"))
    assert "| n/a | n/a |" in row


def test_a_swept_gate_beyond_the_other_is_one_line(tmp_path, capsys):
    one_line_error(*run_cli(capsys, "sweep", BUNDLED_DATA, "--param", "gate=0.5,0.99999", "--save", tmp_path / "x.rrd"),
                   "gate=0.99999", "new_landmark_gate: expected at least the pairing gate (0.99999), found 0.9999")


def test_jcbb_pairs_a_scan_deeper_than_pythons_recursion_limit():
    m = 400  # returns, each inside one landmark's gate only: the search is m levels deep
    D2 = np.full((m, m), 1e6)
    np.fill_diagonal(D2, 0.5)
    nu = np.zeros((m, m, 2))
    Q = np.tile(0.01 * np.eye(2), (m, 1, 1))
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(150)  # as a scan of thousands of returns meets the default 1000
    try:
        found = jcbb(D2, nu, Q, np.arange(m), 1e-4 * np.eye(2 * m), 0.99, chi2_gate(0.99, 2), budget=10 * m)
    finally:
        sys.setrecursionlimit(limit)
    assert not found.budget_spent and found.pairing.tolist() == list(range(m)) and found.joint_d2 == 0.0
