"""``slamviz eval`` output: the JSON object and the human table, checked against the engine."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, COURSE_TRUTH, slamviz

from slamviz.core.evaluation import landmark_errors
from slamviz.core.filters import EkfSlam, FilterConfig
from slamviz.core.models.course import Sigmas
from slamviz.core.run import run
from slamviz.dataset import parse_course, parse_truth


@pytest.mark.parametrize("update, cross", [("sequential", "zero"), ("batch", "exact")])
def test_json_is_one_object_equal_to_the_engine(update, cross):
    result = slamviz(
        "eval", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--json",
        "--update", update, "--init-cross-cov", cross, "--sigma-r", "0.1",
    )
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)  # fails if anything else is on stdout
    config = FilterConfig(sigmas=Sigmas(sigma_r=0.1), update=update, init_cross_cov=cross)
    engine = EkfSlam(config)
    data = parse_course(BUNDLED_DATA)
    initial = EkfSlam(config)
    initial.initialise(data.first)
    run(engine, data)
    assert out["k"] == 6 and out["update"] == update and out["init_cross_cov"] == cross
    assert out["sigmas"] == {
        "sigma_x": 0.25, "sigma_y": 0.1, "sigma_alpha": 0.1, "sigma_beta": 0.01, "sigma_r": 0.1
    }
    assert out["final_state"] == engine.x.tolist()  # full precision: exact equality
    assert out["initial_covariance"] == initial.P.tolist()
    assert out["final_covariance"] == engine.P.tolist()
    truth = parse_truth(str(BUNDLED_TRUTH), 6)
    errors = landmark_errors(engine, truth)
    assert [l["index"] for l in out["landmarks"]] == list(range(6))
    for j, row in enumerate(out["landmarks"]):
        assert row["estimate"] == engine.x[3 + 2 * j : 5 + 2 * j].tolist()
        assert row["truth"] == truth.landmarks[j].tolist()
        assert row["euclidean"] == errors.euclidean[j]
        assert row["mahalanobis"] == errors.mahalanobis[j]


def test_json_without_truth_has_no_landmarks():
    out = json.loads(slamviz("eval", str(BUNDLED_DATA), "--json").stdout)
    assert "landmarks" not in out and len(out["final_state"]) == 15


def test_human_table_and_printed_covariances():
    result = slamviz("eval", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--print-cov")
    assert result.returncode == 0
    engine = run(EkfSlam(), parse_course(BUNDLED_DATA))
    errors = landmark_errors(engine, parse_truth(str(BUNDLED_TRUTH), 6))
    lines = result.stdout.splitlines()
    rows = [line for line in lines if line.startswith("L")]
    assert len(rows) == 6
    for j, row in enumerate(rows):
        fields = row.replace("(", " ").replace(")", " ").replace(",", " ").split()
        assert fields[0] == f"L{j}"
        np.testing.assert_allclose([float(f) for f in fields[1:]], [
            *errors.estimates[j], *errors.truth[j], errors.euclidean[j], errors.mahalanobis[j]
        ], atol=5e-5)
    assert "covariance after initialisation:" in result.stdout
    final_block = result.stdout.split("final covariance:\n")[1]
    printed = np.array([[float(v) for v in line.strip(" []").split()] for line in final_block.splitlines()])
    np.testing.assert_allclose(printed, engine.P, atol=5e-5)


def test_course_data_initial_block_and_final_errors(course_file):
    out = json.loads(slamviz("eval", str(course_file), "--truth", COURSE_TRUTH, "--json").stdout)
    block = np.array(out["initial_covariance"])[3:5, 3:5]
    np.testing.assert_array_equal(np.round(block, 4), [[0.3651, -0.1791], [-0.1791, 0.0963]])
    distances = [l["euclidean"] for l in out["landmarks"]]
    assert max(distances) < 0.01, distances


def test_course_data_of_every_year_parses_and_runs(course_file):
    for path in sorted(course_file.parent.glob("course_data*.txt")):
        data = parse_course(path)
        assert data.k == 6
        engine = run(EkfSlam(), data)
        assert np.all(np.isfinite(engine.P))


def test_mahalanobis_distances_equal_the_inverse_blocks_and_are_nan_without_one():
    from slamviz.core.evaluation import _mahalanobis

    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 2, 2))
    P = A @ A.transpose(0, 2, 1) + 1e-3 * np.eye(2)
    e = rng.normal(size=(50, 2))
    P[7] = [[1.0, 2.0], [2.0, 1.0]]  # indefinite
    P[9] = [[0.0, 0.0], [0.0, 1.0]]  # semi-definite
    keep = np.setdiff1d(np.arange(50), [7, 9])
    expected = np.sqrt(np.einsum("ij,ijk,ik->i", e[keep], np.linalg.inv(P[keep]), e[keep]))
    with np.errstate(all="ignore"):
        got = _mahalanobis(e, P)
    assert np.isnan(got[[7, 9]]).all()
    np.testing.assert_allclose(got[keep], expected, rtol=1e-10)
