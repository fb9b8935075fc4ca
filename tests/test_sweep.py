"""``slamviz sweep``: a study's runs equal separate evals, and its table equals the runs."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rrd
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, slamviz

from slamviz.sinks.rerun import style

FLAG = {"sigma_x": "--sigma-x", "sigma_y": "--sigma-y", "sigma_alpha": "--sigma-alpha",
        "sigma_beta": "--sigma-beta", "sigma_r": "--sigma-r"}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "study.rrd"
    result = slamviz("sweep", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--study", "sigmas",
                     "--json", "--save", str(out), timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), out


def test_the_sigma_study_has_fifteen_runs_each_equal_to_its_own_eval(study):
    report, _ = study
    runs = report["runs"]
    assert len(runs) == 15
    assert {name for r in runs for name in r["params"]} == set(FLAG)
    for run in runs:
        (name, value), = run["params"].items()
        alone = json.loads(slamviz("eval", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--json",
                                   FLAG[name], repr(value)).stdout)
        assert run["final_state"] == alone["final_state"], run["name"]
        assert run["mean_euclidean"] == pytest.approx(np.mean([l["euclidean"] for l in alone["landmarks"]]), rel=1e-12)
        assert run["mean_mahalanobis"] == pytest.approx(np.mean([l["mahalanobis"] for l in alone["landmarks"]]), rel=1e-12)
    defaults = {"sigma_x": 0.25, "sigma_y": 0.1, "sigma_alpha": 0.1, "sigma_beta": 0.01, "sigma_r": 0.08}
    for name, default in defaults.items():
        values = sorted(v for r in runs for n, v in r["params"].items() if n == name)
        np.testing.assert_allclose(values, [0.1 * default, default, 10 * default])


def test_one_recording_holds_every_run_and_the_table_equals_the_runs(study):
    report, out = study
    entities = rrd.entities(out)
    for run in report["runs"]:
        assert f"/runs/{run['name'].replace('=', '_')}/world/robot/covariance/updated" in entities
        _, last = rrd.rows(out, f"runs/{run['name'].replace('=', '_')}/covariance/P")[-1]
        final = rrd.tensor(last)
        x = run["final_state"]
        assert final.shape == (len(x), len(x))
    ((_, doc),) = rrd.rows(out, "sweep/comparison")
    table = doc["TextDocument:text"][0].splitlines()[2:]
    assert len(table) == 15
    for line, run in zip(table, report["runs"]):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == run["name"]
        _, last = rrd.rows(out, f"runs/{run['name'].replace('=', '_')}/covariance/P")[-1]
        sigma = np.sqrt(np.diag(rrd.tensor(last))[:3])
        np.testing.assert_allclose([float(c) for c in cells[1:4]], sigma, atol=5e-5)
        assert float(cells[4]) == pytest.approx(run["mean_euclidean"], abs=5e-5)
        assert float(cells[5]) == pytest.approx(run["mean_mahalanobis"], abs=5e-5)
    views = rrd.blueprint_views(out)
    assert sum(kind == "2D" for kind in views.values()) == 15 and "Comparison" in views


def test_param_values_are_checked(tmp_path):
    result = slamviz("sweep", str(BUNDLED_DATA), "--param", "sigma_q=1,2", "--save", str(tmp_path / "x.rrd"))
    assert result.returncode == 2 and "'sigma_q' is not a filter option" in result.stderr
    result = slamviz("sweep", str(BUNDLED_DATA), "--param", "update=sideways", "--save", str(tmp_path / "x.rrd"))
    assert result.returncode == 2 and "update takes sequential, batch, not sideways" in result.stderr


def test_every_filter_option_can_be_swept():
    from slamviz.core.filters import FilterConfig
    from slamviz.studies.sweep import parse_param, plan

    runs = plan([parse_param("pose_sigmas=0.001:0.001:0.001,0.02:0.02:0.1"), parse_param("init-cross-cov=exact"),
                 parse_param("sigma-r=0.5")])
    assert [r.name for r in runs] == ["pose_sigmas=0.001:0.001:0.001", "pose_sigmas=0.02:0.02:0.1",
                                      "init_cross_cov=exact", "sigma_r=0.5"]
    configs = [r.config(FilterConfig()) for r in runs]
    assert configs[0].initial_pose_sigmas == (0.001, 0.001, 0.001)
    assert configs[2].init_cross_cov == "exact" and configs[3].sigmas.sigma_r == 0.5
    assert runs[0].path == "pose_sigmas_0.001-0.001-0.001"


def test_each_parameters_runs_share_a_plot_coloured_by_value_and_named_so(study):
    """The 15 runs once shared one plot whose legend covered steps 0-10 and cut two entries, its
    six colours repeating. Now each parameter has its plot, its runs blue to orange by value, and
    the plot's name says which colour is which (the series' style is static: the last logged wins)."""
    report, out = study
    views = rrd.blueprint_views(out)
    for parameter in ("sigma_x", "sigma_y", "sigma_alpha", "sigma_beta", "sigma_r"):
        runs = sorted((r for r in report["runs"] if r["name"].startswith(parameter + "=")),
                      key=lambda r: float(r["name"].split("=")[1]))
        colours = []
        for run in runs:
            rows = [row for step, row in rrd.rows(out, f"runs/{run['name'].replace('=', '_')}/metrics/landmark_variance")
                    if step is None]
            assert rows[-1]["SeriesLines:names"] == [run["name"]]
            colours.append(tuple(rrd.rgba(rows[-1]["SeriesLines:colors"][0]))[:3])
        assert colours == [tuple(c) for c in style.run_colors(3)]  # smallest blue, white, largest orange
        low, mid, high = (r["name"].split("=")[1] for r in runs)
        assert views[f"{parameter}: {low} blue, {mid} white, {high} orange"] == "TimeSeries"


def test_the_panels_share_bounds_that_hold_every_runs_ellipses(tmp_path):
    """At sigma_x = 2.5 the pose ellipses ran off the panels, whose bounds came from the data alone."""
    out = tmp_path / "s.rrd"
    done = slamviz("sweep", str(BUNDLED_DATA), "--param", "sigma_x=0.025,0.25,2.5", "--workers", "1", "--save", str(out))
    assert done.returncode == 0, done.stderr
    bounds = rrd.view_bounds(out)
    panels = [bounds[name] for name in ("sigma_x=0.025", "sigma_x=0.25", "sigma_x=2.5")]
    assert all(b == panels[0] for b in panels)  # one frame for every run
    (x0, x1), (y0, y1) = panels[0]["x_range"], panels[0]["y_range"]
    for entity in ("world/robot/covariance/predicted", "world/robot/covariance/updated",
                   "world/landmarks/covariance/history"):
        for path in (f"runs/sigma_x_{v}/{entity}" for v in ("0.025", "0.25", "2.5")):
            points = np.vstack([s for _, row in rrd.rows(out, path) for s in rrd.strips(row)])
            assert (x0 <= points[:, 0]).all() and (points[:, 0] <= x1).all(), path
            assert (y0 <= -points[:, 1]).all() and (-points[:, 1] <= y1).all(), path  # y-up views
