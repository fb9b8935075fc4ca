"""Divergence is an answer, not a number: every extreme but legal input of issue 16 ends in a
working run with finite strict JSON, or in one line naming the step, the source line and what
broke (exit 2); the checks themselves against hand-made broken states."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH
from inprocess import one_line_error, run_cli, strict_json

import slamviz
from slamviz.core.divergence import _correlations_valid, check_blocks, check_numbers
from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.run import run, run_steps
from slamviz.core.steps import PoseBelief, StateSnapshot
from slamviz.dataset import load
from slamviz.errors import DataError, DivergenceError, SlamvizError

pytestmark = pytest.mark.filterwarnings("error")  # a RuntimeWarning would be a second line on stderr

FIRST = "1.1\t6.7\t1.3\t12.4\n"
HUGE_ODOMETRY = "ODOMETRY 0 1 0.5 0 0 1e300 0 0 1e300 0 1e300\n"
ORDINARY = (
    "LANDMARK 1 7 5.0 1.0 0.4 0.1 0.3\nLANDMARK 1 8 4.0 -2.0 0.2 0 0.2\n"
    "ODOMETRY 1 2 1.0 0.2 -0.05 0.0001 0 0 4e-06 0 4e-06\nLANDMARK 2 7 4.1 0.9 0.4 0 0.4\n"
)
#: sensor noise 1e-6 against motion noise 1e3: variances 1e-12 beside 1e6, beyond double precision.
#: Which step first loses positive definiteness then depends on rounding (numpy 2.4 moved it from
#: step 6 to step 4), so these runs are checked for the cause, not the step.
TIGHT = ("--sigma-x", "1e3", "--sigma-beta", "1e-6", "--sigma-r", "1e-6")

BREAKDOWNS = [
    ("huge odometry covariance", HUGE_ODOMETRY + ORDINARY, (),
     ["the covariance lost positive definiteness at step 4 (line 5): S of landmark 7 has no Cholesky factor",
      "variances from 0.4 to 2.6e+301", "beyond what double precision resolves"]),
    ("huge odometry covariance after a landmark", "LANDMARK 0 5 3 1 0.4 0 0.4\n" + HUGE_ODOMETRY
     + "LANDMARK 1 5 2.5 1 0.4 0 0.4\n", (),
     ["the covariance lost positive definiteness at step 2 (line 3): the pose's 3x3 block is not positive definite"]),
    ("huge landmark covariance", "LANDMARK 0 5 3 1 1e308 0 1e308\n", (),
     ["the covariance is no longer finite at step 0 (line 1): the variance of L5.x is inf"]),
    ("a range of 1e200", FIRST + "3 0\n1.1 1e200 1.3 12.0\n", (),
     ["the NIS is not finite at step 2 (line 3): landmark 0's innovation (", "1e+200)"]),
    ("a range of 1e308", FIRST + "3 0\n1.1 1e308 1.3 12.0\n", (),
     ["the state is no longer finite at step 2 (line 3): x = -inf"]),
    ("a range of 1e308, batch", FIRST + "3 0\n1.1 1e308 1.3 12.0\n", ("--update", "batch"),
     ["the state is no longer finite at step 2 (line 3): x = nan"]),
    ("a control of 1e308", FIRST + "1e308 0.0\n1.1 6.0 1.3 12.0\n", (),
     ["the covariance is no longer finite at step 1 (line 2): the variance of y is inf"]),
    ("a range of 1e-170 measured again", "1.1\t1e-170\t1.3\t12.4\n1.1 3 1.3 12.0\n", (),
     ["the measurement Jacobian is not finite at step 1 (line 2): landmark 0 is predicted at z = (1.1, 1e-170)"]),
    ("tight sigmas, sequential", None, TIGHT,
     ["the covariance lost positive definiteness at step ", "has no Cholesky factor",
      "beyond what double precision resolves"]),
    ("tight sigmas, batch", None, TIGHT + ("--update", "batch"),
     ["the covariance lost positive definiteness at step ", "S of landmarks [0, 1, 2, 3, 4, 5]",
      "beyond what double precision resolves"]),
    ("a truth beyond double precision", FIRST + "3 0\n1.1 5 1.3 11\n", ("--truth=-1.7e308,0;3,12",),
     ["the Mahalanobis distance of landmark 0 from its truth is beyond double precision: estimate ("]),
]


@pytest.mark.parametrize("content, options, parts", [b[1:] for b in BREAKDOWNS], ids=[b[0] for b in BREAKDOWNS])
def test_a_breakdown_is_one_line_naming_the_step_and_line(tmp_path, capsys, content, options, parts):
    data = BUNDLED_DATA if content is None else tmp_path / "d.txt"
    if content is not None:
        data.write_text(content)
    line = one_line_error(*run_cli(capsys, "eval", data, "--json", *options))
    located = not any(o.startswith("--truth") for o in options)  # the evaluation's error names no file
    assert line.startswith(f"slamviz: {data}: " if located else "slamviz: the "), line
    for part in parts:
        assert part in line


WORKING = [
    ("a truth of -1e300", FIRST + "3 0\n1.1 5 1.3 11\n", ("--truth=-1e300,0;3,12",)),
    ("a range of 1e-170 on the first line, then a move", "1.1\t1e-170\t1.3\t12.4\n3 0\n1.1 3 1.3 12.0\n", ()),
    ("a range of 1e-170 after a move", FIRST + "3 0\n1.1 1e-170 1.3 12.0\n3 0\n1.1 5 1.3 11\n", ()),
]


@pytest.mark.parametrize("content, options", [w[1:] for w in WORKING], ids=[w[0] for w in WORKING])
def test_extreme_inputs_that_the_filter_survives_give_finite_strict_json(tmp_path, capsys, content, options):
    (tmp_path / "d.txt").write_text(content)
    code, out, err = run_cli(capsys, "eval", tmp_path / "d.txt", "--json", *options)
    assert code == 0 and err == "", err
    result = strict_json(out)
    assert np.all(np.diagonal(result["final_covariance"]) > 0)
    for row in result.get("landmarks", ()):  # the distances, derived here from the printed numbers
        e = np.subtract(row["estimate"], row["truth"])
        assert row["euclidean"] == pytest.approx(math.hypot(*e), rel=1e-12)
        assert math.isfinite(row["mahalanobis"]) and row["mahalanobis"] > 0


def test_a_truth_of_minus_1e300_is_about_1e300_away(tmp_path, capsys):
    (tmp_path / "d.txt").write_text(FIRST + "3 0\n1.1 5 1.3 11\n")
    out = strict_json(run_cli(capsys, "eval", tmp_path / "d.txt", "--json", "--truth=-1e300,0;3,12")[1])
    assert out["landmarks"][0]["euclidean"] == pytest.approx(1e300, rel=1e-15)  # sqrt(x^2 + y^2) would overflow


def test_an_indefinite_P_with_sound_variances_is_caught_at_the_end(tmp_path, capsys):
    """A huge odometry covariance after a landmark is initialised: every per-step check passes
    (variances, blocks), yet P has a negative eigenvalue; eval factorises the P it reports."""
    path = tmp_path / "d.txt"
    path.write_text(
        HUGE_ODOMETRY + "LANDMARK 1 5 2.5 1 0.4 0 0.4\n"
        "ODOMETRY 1 2 0.5 0 0 0.01 0 0 0.01 0 0.01\nODOMETRY 2 3 0.5 0 0 0.01 0 0 0.01 0 0.01\n"
    )
    data = load(path)
    engine = run(filter_for(data, FilterConfig(initial_pose_sigmas=(1e-3,) * 3)), data)  # the per-step checks pass
    assert np.all(engine.variances() > 0) and np.linalg.eigvalsh(engine.P).min() < -1e280
    line = one_line_error(*run_cli(capsys, "eval", path, "--json"))
    assert "lost positive definiteness at step 4 (line 4): the whole P (5 x 5) has no Cholesky factor" in line


def test_play_writes_nothing_and_leaves_an_existing_file_when_the_filter_breaks(tmp_path, capsys):
    existing = tmp_path / "run.rrd"
    existing.write_bytes(b"the previous recording")
    code, out, err = run_cli(capsys, "play", BUNDLED_DATA, *TIGHT, "--save", existing)
    one_line_error(code, out, err, "lost positive definiteness at step ", "beyond what double precision resolves")
    assert existing.read_bytes() == b"the previous recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]


def test_a_sweep_run_that_breaks_is_named_and_its_error_crosses_the_process_boundary(capsys):
    code, out, err = run_cli(capsys, "sweep", BUNDLED_DATA, *TIGHT, "--param", "sigma_x=0.25,1e3", "--json",
                             "--workers", "1")
    line = one_line_error(code, out, err, "sweep run sigma_x=1000: ", "lost positive definiteness at step ")
    assert "has no Cholesky factor" in line and "beyond what double precision resolves" in line


def test_consistency_json_is_strict_when_no_landmark_is_ever_seen(capsys):
    code, out, err = run_cli(capsys, "consistency", "loop", "--range", "0.001", "--runs", "2", "--workers", "1",
                             "--json")
    assert code == 0, err
    result = strict_json(out)
    assert result["nis"]["fraction_in_band"] is None and set(result["nis"]["mean_per_step"]) == {None}
    assert all(v is not None for v in result["nees"]["mean_per_step"])


def test_a_consistency_run_that_breaks_is_named(capsys):
    code, out, err = run_cli(capsys, "consistency", "loop", "--runs", "2", "--workers", "1", "--json",
                             "--sim-sigma-x", "1e3", *TIGHT)
    one_line_error(code, out, err, "slamviz: consistency run 0: the covariance lost positive definiteness at step ")


def test_a_consistency_run_that_breaks_beside_others_names_its_jacobians(capsys):
    code, out, err = run_cli(capsys, "consistency", "loop", "--runs", "2", "--workers", "1", "--jacobians",
                             "first-estimate,current", "--sim-sigma-x", "1e3", *TIGHT)
    one_line_error(code, out, err, "slamviz: --jacobians first-estimate: consistency run 0: the covariance lost positive definiteness")


def test_a_choice_that_diverges_beside_others_is_reported_and_the_others_kept(capsys, monkeypatch, tmp_path):
    import slamviz.cli.consistency as consistency

    real = consistency.monte_carlo

    def diverging_for_fej(scenario, config, *args, **kwargs):
        if config.jacobians == "first-estimate":
            raise DivergenceError("the pose NEES is not finite", "why").at(7, 8, "consistency run 3")
        return real(scenario, config, *args, **kwargs)

    monkeypatch.setattr(consistency, "monte_carlo", diverging_for_fej)
    code, out, err = run_cli(capsys, "consistency", "loop", "--runs", "2", "--steps", "6", "--workers", "1", "--jacobians",
                             "current,first-estimate", "--json", "--save", tmp_path / "c.rrd")
    assert code == 1
    report = strict_json(out)["by_jacobians"]
    assert report["current"]["nees"]["fraction_in_band"] is not None
    assert report["first-estimate"] == {"diverged": "--jacobians first-estimate: consistency run 3: the pose NEES is not "
                                                    "finite at step 7 (line 8): why"}
    code, out, err = run_cli(capsys, "consistency", "loop", "--runs", "2", "--steps", "6", "--workers", "1", "--jacobians",
                             "current,first-estimate", "--save", tmp_path / "c.rrd")
    assert code == 1 and "first-estimate Jacobians: diverged, consistency run 3: the pose NEES" in out + err


def test_the_errors_survive_pickling_as_worker_processes_send_them():
    for error in (DivergenceError("what", "why").at(3, 4, "f.txt"), DataError("f.txt", 2, "expected x, found y")):
        again = pickle.loads(pickle.dumps(error))
        assert type(again) is type(error) and str(again) == str(error)
    assert str(DivergenceError("what", "why").at(3, 4, "f.txt")) == "f.txt: what at step 3 (line 4): why"


def test_the_python_api_raises_the_located_error(tmp_path):
    (tmp_path / "d.txt").write_text(FIRST + "1e308 0.0\n1.1 6.0 1.3 12.0\n")
    with pytest.raises(DivergenceError) as caught:
        list(slamviz.run(slamviz.load(tmp_path / "d.txt")))
    assert isinstance(caught.value, SlamvizError) and (caught.value.step, caught.value.line) == (1, 2)


def test_no_correction_hands_a_broken_state_on(tmp_path):
    """Sequential mode: the first landmark's correction breaks the state; the check stops the
    update before the second correction runs and before anyone is handed the broken state."""
    (tmp_path / "d.txt").write_text(FIRST + "3 0\n1.1 1e308 1.3 12.0\n")
    data = load(tmp_path / "d.txt")
    handed = []
    with pytest.raises(DivergenceError, match=r"at step 2 \(line 3\)"):
        for _ in run_steps(filter_for(data), data, lambda innovations: handed.append(innovations)):
            pass
    assert handed == []


def test_the_bundled_run_is_not_touched_by_the_checks():
    data = load(BUNDLED_DATA, str(BUNDLED_TRUTH))
    steps = list(run_steps(engine := filter_for(data), data))
    assert len(steps) == 59 and np.isfinite(engine.P).all()


# -- the checks on hand-made states ------------------------------------------------------------


def state(P: np.ndarray, x: np.ndarray | None = None) -> tuple[StateSnapshot, PoseBelief]:
    n = len(P)
    x = np.zeros(n) if x is None else x
    ids = tuple(range(3, 3 + (n - 3) // 2))
    return StateSnapshot(x, P, ids), PoseBelief(x[:3], P[:3, :3])


def healthy(n: int = 7) -> np.ndarray:
    A = np.random.default_rng(n).normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


def test_a_healthy_state_passes():
    snapshot, pose = state(healthy())
    check_numbers(snapshot)
    check_blocks(snapshot, pose)


def entry(P: np.ndarray, i: int, j: int, value: float) -> None:
    P[i, j] = P[j, i] = value


def strong_correlation(P: np.ndarray, i: int, j: int, rho: float) -> None:
    """P_ij = rho sqrt(P_ii P_jj): |rho| > 1 breaks positive definiteness, the variances unchanged."""
    entry(P, i, j, rho * math.sqrt(P[i, i] * P[j, j]))


BROKEN = [
    ("x nan", lambda x, P: x.__setitem__(6, np.nan), "the state is no longer finite: L4.y = nan"),
    ("negative variance", lambda x, P: entry(P, 2, 2, -1e-10),
     "the covariance lost positive definiteness: the variance of theta is -1e-10"),
    ("infinite variance", lambda x, P: entry(P, 4, 4, np.inf),
     "the covariance is no longer finite: the variance of L3.y is inf"),
    ("pose block", lambda x, P: strong_correlation(P, 0, 2, 1.2),
     "the covariance lost positive definiteness: the pose's 3x3 block is not positive definite"),
    ("landmark block", lambda x, P: strong_correlation(P, 3, 4, 1.5),
     "the covariance lost positive definiteness: landmark 3's x-y correlation is 1.5"),
]


@pytest.mark.parametrize("breakage, message", [b[1:] for b in BROKEN], ids=[b[0] for b in BROKEN])
def test_each_broken_state_is_named(breakage, message):
    P, x = healthy(), np.zeros(7)
    breakage(x, P)
    snapshot, pose = state(P, x)
    with pytest.raises(DivergenceError) as caught:
        check_numbers(snapshot)
        check_blocks(snapshot, pose)
    assert str(caught.value).startswith(message), str(caught.value)


@pytest.mark.parametrize("scale", [1e-300, 1.0, 1e300])
def test_the_pose_block_test_agrees_with_the_eigenvalues_at_every_scale(scale):
    """Sylvester's criterion on correlations, against eigvalsh of the matrix scaled to 1."""
    rng = np.random.default_rng(3)
    agreed = 0
    for _ in range(400):
        sigma = rng.uniform(0.5, 2.0, 3)
        R = np.eye(3)
        R[np.triu_indices(3, 1)] = R[np.tril_indices(3, -1)] = rng.uniform(-1, 1, 3)
        C = R * np.outer(sigma, sigma) * scale
        eigen = np.linalg.eigvalsh(R * np.outer(sigma, sigma)).min()
        if abs(eigen) > 1e-9:  # not on the boundary, where rounding may go either way
            assert _correlations_valid(C.tolist()) == (eigen > 0)
            agreed += 1
    assert agreed > 350
