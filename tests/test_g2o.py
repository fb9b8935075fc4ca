"""2D g2o files: a tiny file parsed as derived by hand, the matrix convention against gtsam's own
reader, gtsam's shipped files as named datasets (through compare too), the writer read back by
gtsam and by slamviz, and every rejection as one FILE:LINE line with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import slamviz
from inprocess import one_line_error, run_cli

from slamviz.core.filters import FilterConfig, filter_for
from slamviz.core.records import Measurement, Odometry
from slamviz.core.run import run
from slamviz.dataset import load

try:
    import gtsam
except ImportError:  # the optional datasets extra (the test extra installs it)
    gtsam = None
needs_gtsam = pytest.mark.skipif(gtsam is None, reason="needs the optional gtsam package: its reader and its files")

# Information matrices chosen so that their inverses are known by hand; the landmark edges come
# after the odometry and out of time order (pose 0's last), as in gtsam's files.
TINY = """\
VERTEX_SE2 0 0 0 0
VERTEX_SE2 1 1 0 0.1
VERTEX_XY 7 5 1
EDGE_SE2 0 1 1.0 0.0 0.1 4 0 0 25 0 100
EDGE_SE2 1 2 1.0 0.2 -0.05 40 2 1 30 3 20
LANDMARK2 1 7 5.0 1.0 2 1 2
EDGE_SE2_XY 1 8 4.0 -2.0 10 0 10
EDGE_SE2_XY 0 8 4.5 -1.0 10 0 10

EDGE_SE2_XY 2 7 3.1 0.9 10 0 10
"""
FULL = np.array([[40.0, 2, 1], [2, 30, 3], [1, 3, 20]])


@pytest.fixture
def tiny(tmp_path):
    (path := tmp_path / "tiny.g2o").write_text(TINY)
    return path


def test_a_tiny_g2o_file_parses_into_the_pose_chain_with_each_poses_sightings(tiny):
    data = load(tiny)
    assert data.format == "g2o" and data.model == "relative-pose" and data.k == 2
    assert data.first.landmark_ids == (8,) and data.first.line == 8
    np.testing.assert_array_equal(data.first.z, [[4.5, -1.0]])
    assert [type(r) for r in data.records] == [Odometry, Measurement, Odometry, Measurement]
    first, seen, second, last = data.records
    np.testing.assert_array_equal(first.delta, [1.0, 0.0, 0.1])
    np.testing.assert_allclose(first.cov, np.diag([0.25, 0.04, 0.01]), rtol=1e-15)  # 1/4, 1/25, 1/100
    np.testing.assert_allclose(second.cov @ FULL, np.eye(3), atol=1e-15)  # I12 I13 I23 mirrored
    assert seen.landmark_ids == (7, 8) and seen.line == 6
    np.testing.assert_allclose(seen.cov[0], np.array([[2, -1], [-1, 2]]) / 3, rtol=1e-15)  # [[2, 1], [1, 2]]^-1
    np.testing.assert_allclose(seen.cov[1], np.eye(2) / 10, rtol=1e-15)
    assert last.landmark_ids == (7,) and last.line == 10


def between_factors(path):
    graph, _ = gtsam.readG2o(str(path), False)
    factors = [graph.at(i) for i in range(graph.size())]
    return [f for f in factors if isinstance(f, gtsam.BetweenFactorPose2)]


@needs_gtsam
@pytest.mark.parametrize("name", ["tiny", "city-trees-1k", "victoria-park-1k"])
def test_edge_se2_matrices_are_information_as_gtsams_readg2o_reads_them(name, tiny):
    path = tiny if name == "tiny" else load(name).path
    odometry = [r for r in load(path).records if isinstance(r, Odometry)]
    factors = between_factors(path)
    assert len(factors) == len(odometry) > 0
    for factor, record in zip(factors, odometry):
        measured = factor.measured()
        np.testing.assert_allclose([measured.x(), measured.y(), measured.theta()], record.delta, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(factor.noiseModel().covariance(), record.cov, rtol=1e-9, atol=1e-15)


@needs_gtsam
def test_landmark2_shares_the_convention_of_edge_se2_in_gtsams_victoria_park_file():
    """gtsam reads no landmark edge; victoriaPark_reduced_1k.g2o is the start of victoria_park.txt
    (iSAM, covariances) with every entry of every matrix, odometry and sighting alike, written as
    1/sqrt(c): read as information (as gtsam reads its EDGE_SE2), both give sqrt(c)."""
    g2o, isam = load("victoria-park-1k"), load("victoria-park")

    def by_pose(data):
        pose, odometry, sightings = 0, [], {}
        for record in (data.first, *data.records):
            if isinstance(record, Odometry):
                odometry.append(record.cov)
                pose += 1
            else:
                sightings.update({(pose, j): cov for j, cov in zip(record.landmark_ids, record.cov)})
        return odometry, sightings

    (g2o_odometry, g2o_sightings), (isam_odometry, isam_sightings) = by_pose(g2o), by_pose(isam)
    for ours, theirs in zip(g2o_odometry, isam_odometry):
        np.testing.assert_allclose(ours, np.sqrt(theirs), rtol=1e-6)
    shared = set(g2o_sightings) & set(isam_sightings)
    assert len(shared) > 500
    for key in shared:
        np.testing.assert_allclose(g2o_sightings[key], np.sqrt(isam_sightings[key]), rtol=1e-6)


@needs_gtsam
@pytest.mark.parametrize("name, landmarks, observations", [("city-trees-1k", 66, 406), ("victoria-park-1k", 48, 606)])
def test_gtsams_g2o_files_are_named_datasets_the_filter_runs(name, landmarks, observations):
    path = slamviz("fetch-path", name).stdout.strip()
    assert path.endswith(".g2o") and "gtsam" in path
    data = load(name)
    assert data.k == landmarks and data.controls == 999
    assert sum(len(r.landmark_ids) for r in (data.first, *data.records) if isinstance(r, Measurement)) == observations
    engine = run(filter_for(data, FilterConfig(initial_pose_sigmas=(1e-3, 1e-3, 1e-3))), data)
    assert len(engine.landmark_ids) == landmarks and np.linalg.eigvalsh(engine.P).min() > 0


@needs_gtsam
def test_compare_runs_on_a_g2o_dataset(tmp_path):
    result = slamviz("compare", "city-trees-1k", "--json", "--save", str(tmp_path / "c.rrd"))
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["poses"] == 1000 and out["landmarks"] == 66 and out["batch_iterations"] > 0


@needs_gtsam
def test_export_g2o_is_read_back_by_gtsam_and_by_slamviz(tiny, tmp_path):
    out = tmp_path / "out.g2o"
    result = slamviz("export-g2o", str(tiny), "-o", str(out))
    assert result.returncode == 0, result.stderr
    data, back = load(tiny), load(out)
    _, values = gtsam.readG2o(str(out), False)
    base = 9  # poses are numbered after the landmark ids 7 and 8
    odometry = [r for r in data.records if isinstance(r, Odometry)]
    pose = gtsam.Pose2()
    assert np.allclose(values.atPose2(base).matrix(), pose.matrix())
    for k, (factor, record) in enumerate(zip(between_factors(out), odometry, strict=True)):
        assert (factor.keys()[0], factor.keys()[1]) == (base + k, base + k + 1)
        np.testing.assert_array_equal(factor.measured().matrix(), gtsam.Pose2(*record.delta).matrix())
        np.testing.assert_allclose(factor.noiseModel().covariance(), record.cov, rtol=1e-12)
        pose = pose.compose(gtsam.Pose2(*record.delta))  # the initial guesses: dead reckoning
        np.testing.assert_allclose(values.atPose2(base + k + 1).matrix(), pose.matrix(), atol=1e-12)
    start = gtsam.Pose2(*[1.0, 0.0, 0.1])  # landmark 7 is first seen from pose 1
    np.testing.assert_allclose(values.atPoint2(gtsam.symbol("l", 7)), start.transformFrom(np.array([5.0, 1.0])), atol=1e-12)
    assert [type(r) for r in back.records] == [type(r) for r in data.records]
    for ours, theirs in zip((data.first, *data.records), (back.first, *back.records)):
        if isinstance(ours, Odometry):
            np.testing.assert_array_equal(theirs.delta, ours.delta)
        else:
            assert theirs.landmark_ids == ours.landmark_ids
            np.testing.assert_array_equal(theirs.z, ours.z)
        np.testing.assert_allclose(theirs.cov, ours.cov, rtol=1e-12)


def test_export_g2o_refuses_course_data_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "course.txt").write_text("1.1 6.7 1.3 12.4\n3 0\n")
    line = one_line_error(*run_cli(capsys, "export-g2o", tmp_path / "course.txt", "-o", tmp_path / "out.g2o"))
    assert "robot-frame points, not the course model's records" in line and "'slamviz compare' solves" in line
    assert not (tmp_path / "out.g2o").exists()


EDGE = "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1"
BAD = [
    (EDGE + "\nFOO 1 2\n",
     "bad.g2o:2: expected a 2D g2o tag (VERTEX_SE2, VERTEX_XY, EDGE_SE2, EDGE_SE2_XY, LANDMARK2), found 'FOO'"),
    ("VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n",
     "bad.g2o:1: expected a 2D g2o tag (VERTEX_SE2, VERTEX_XY, EDGE_SE2, EDGE_SE2_XY, LANDMARK2), found 'VERTEX_SE3:QUAT'"),
    ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0\n", "bad.g2o:1: expected 11 fields after EDGE_SE2, found 10"),
    ("VERTEX_XY 3 1\n", "bad.g2o:1: expected 3 fields after VERTEX_XY, found 2"),
    ("EDGE_SE2 0 x 1 0 0 1 0 0 1 0 1\n", "bad.g2o:1: expected a whole number >= 0, found 'x' (field 3)"),
    ("LANDMARK2 0 5 1 inf 1 0 1\n", "bad.g2o:1: expected finite numbers, found 'inf' (field 5)"),
    (EDGE + "\nEDGE_SE2 1 2 1 0 0 1 0 0 1 0 1\nEDGE_SE2 2 0 1 0 0 1 0 0 1 0 1\n",
     "bad.g2o:3: expected a new pose in field 3, found pose 0 again (a loop closure: a filter cannot use it)"),
    (EDGE + "\nEDGE_SE2 5 6 1 0 0 1 0 0 1 0 1\n",
     "bad.g2o:2: expected pose 1 (the last pose reached) in field 2, found 5"),
    ("EDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1\n", "bad.g2o:1: expected a positive definite information matrix, found 1 0 0 -1 0 1"),
    ("LANDMARK2 0 5 1 2 1 2 1\n", "bad.g2o:1: expected a positive definite information matrix, found 1 2 1"),
    ("LANDMARK2 0 5 1 2 1 0 1\nEDGE_SE2_XY 0 5 1 2 1 0 1\n",
     "bad.g2o:2: expected one observation of landmark 5 per pose, found two"),
    (EDGE + "\nLANDMARK2 1 5 1 2 1 0 1\nLANDMARK2 9 5 1 2 1 0 1\n",
     "bad.g2o:3: expected a pose the EDGE_SE2 lines reach in field 2, found pose 9"),
    ("LANDMARK2 0 5 1 2 1 0 1\nLANDMARK2 4 5 1 2 1 0 1\n",
     "bad.g2o:2: expected a pose the EDGE_SE2 lines reach in field 2, found pose 4"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 0 1 0 0\n", "bad.g2o:2: expected each vertex once, found VERTEX_SE2 0 again (line 1)"),
    ("VERTEX_SE2 0 0 0 0\nVERTEX_XY 0 1 0\n", "bad.g2o: expected EDGE_SE2 or landmark edges (EDGE_SE2_XY, LANDMARK2), found none"),
    (EDGE + "\nEDGE_SE2_XY 1 5 " + "7" * 500 + " 2 1 0 1\n",
     "bad.g2o:2: expected finite numbers, found '" + "7" * 40 + "'... (500 characters) (field 4)"),
]


@pytest.mark.parametrize("content, message", BAD, ids=[m.split(": ", 1)[1][:48] for _, m in BAD])
def test_bad_g2o_input_gives_one_line_and_exit_2(tmp_path, monkeypatch, capsys, content, message):
    (tmp_path / "bad.g2o").write_text(content)
    monkeypatch.chdir(tmp_path)
    assert one_line_error(*run_cli(capsys, "eval", "bad.g2o")) == f"slamviz: {message}"


def test_truth_is_refused_for_g2o_files(tiny, capsys):
    one_line_error(*run_cli(capsys, "eval", tiny, "--truth", "1,2;3,4"), "nor g2o files")
