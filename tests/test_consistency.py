"""Monte Carlo consistency: a filter told the true noise is consistent; one told a tenth is not."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import rrd
from conftest import slamviz

from slamviz.core.consistency import average
from slamviz.core.filters import FilterConfig
from slamviz.core.models.course import Sigmas
from slamviz.core.stats import band
from slamviz.dataset.simulate import Scenario
from slamviz.studies.montecarlo import monte_carlo

MODERATE = Sigmas(sigma_x=0.05, sigma_y=0.02, sigma_alpha=0.01, sigma_beta=0.01, sigma_r=0.05)
TIGHT_PRIOR = (0.001, 0.001, 0.001)  # see the consistency command's help: the course's 0.1 rad
# heading prior makes EKF-SLAM inconsistent by itself, which is not what this test is about.
LOOP = Scenario("loop", steps=100, sigmas=MODERATE, seed=21, start_sigmas=TIGHT_PRIOR)


HONEST_RUNS = 20  # the band is the 95% interval of a 20-run average: 95% of steps in it, if consistent
TOLD_RUNS = 10  # a tenth of the noise puts the average 30x above the band: 10 runs show it plainly


@pytest.fixture(scope="module")
def honest():
    return monte_carlo(LOOP, FilterConfig(sigmas=MODERATE, initial_pose_sigmas=TIGHT_PRIOR), runs=HONEST_RUNS)


def test_matched_noise_keeps_the_average_nees_in_its_band(honest):
    lo, hi = band(3, HONEST_RUNS)
    assert honest.nees.bands[0] == pytest.approx([lo, hi])
    assert honest.nees.fraction_in_band() >= 0.9
    assert honest.nis.fraction_in_band() >= 0.9


def test_a_tenth_of_the_motion_noise_fails_clearly():
    told = dataclasses.replace(MODERATE, sigma_x=0.005, sigma_y=0.002, sigma_alpha=0.001)
    result = monte_carlo(LOOP, FilterConfig(sigmas=told, initial_pose_sigmas=TIGHT_PRIOR), runs=TOLD_RUNS)
    assert result.nees.fraction_in_band() < 0.2
    assert np.nanmean(result.nees.mean) > 5 * band(3, TOLD_RUNS)[1]


def test_average_sums_dof_across_runs_that_saw_different_landmarks():
    values = np.array([[2.0, np.nan], [6.0, 4.0]])
    dofs = np.array([[2, 0], [4, 4]])
    averaged = average(values, dofs)
    np.testing.assert_allclose(averaged.mean, [4.0, 2.0])
    np.testing.assert_allclose(averaged.dof, [3.0, 2.0])
    np.testing.assert_allclose(averaged.bands[0], np.array(band(6, 1)) / 2)
    np.testing.assert_allclose(averaged.bands[1], np.array(band(4, 1)) / 2)


def test_command_json_and_recording(tmp_path):
    out = tmp_path / "c.rrd"
    args = ["consistency", "loop", "--runs", "6", "--steps", "20", "--range", "8", "--workers", "2",
            "--pose-sigmas", "0.001,0.001,0.001", "--json", "--save", str(out)]
    result = slamviz(*args, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["runs"] == 6
    nees, nis = report["nees"], report["nis"]
    assert nees["dof"] == 3 and nees["band"] == pytest.approx(list(band(3, 6)))
    assert len(nees["mean_per_step"]) == 41 and 0 <= nees["fraction_in_band"] <= 1
    assert nis["mean_per_step"][1] is None  # step 1 is a predict: no NIS
    # The recording holds the averaged curves and their bands, step by step.
    means = [(s, r["Scalars:scalars"][0]) for s, r in rrd.rows(out, "consistency/nees/current") if s is not None]
    assert [s for s, _ in means] == list(range(41))
    np.testing.assert_allclose([v for _, v in means], np.array(nees["mean_per_step"]) / 3, rtol=1e-12)  # per dof
    bands = [r["Scalars:scalars"] for s, r in rrd.rows(out, "consistency/nees/band") if s is not None]
    np.testing.assert_allclose(bands[0], np.array(nees["band"]) / 3)
    assert "consistency of loop: 6 runs" in rrd.rows(out, "consistency/summary")[0][1]["TextDocument:text"][0]


@pytest.mark.parametrize("tuned", ["matched", "a tenth of the motion noise"])
def test_the_plots_hold_every_averaged_value_and_the_band(tmp_path, tuned):
    """A badly tuned filter's NEES per dof (tens) was drawn on a fixed [0, 4]: only the band showed."""
    out = tmp_path / "c.rrd"
    tenth = ["--sigma-x", "0.025", "--sigma-y", "0.01", "--sigma-alpha", "0.01"] if tuned != "matched" else []
    done = slamviz("consistency", "course", "--runs", "4", "--workers", "1", *tenth, "--save", str(out), timeout=300)
    assert done.returncode == 0, done.stderr
    ranges = rrd.plot_ranges(out)
    for name, entity in (("Average pose NEES per dof, 95% band grey", "consistency/nees"),
                         ("Average NIS per dof, 95% band grey", "consistency/nis")):
        low, high = ranges[name]
        values = [v for _, row in rrd.rows(out, f"{entity}/current") for v in row.get("Scalars:scalars") or []]
        bands = [v for _, row in rrd.rows(out, f"{entity}/band") for v in row.get("Scalars:scalars") or []]
        assert values and bands
        assert low == 0.0 and max(values + bands) <= high
        assert high == 4.0 or high <= 1.2 * max(values + bands)  # stretched only as far as the data needs
    if tuned != "matched":
        assert ranges["Average pose NEES per dof, 95% band grey"][1] > 10


def test_jacobian_choices_run_side_by_side_on_the_same_draws(tmp_path):
    """Each choice's curve in the recording is its JSON's, beside the band they share; the draws are
    the same (the NIS dof, set by the landmarks each run sees, agree)."""
    out = tmp_path / "c.rrd"
    choices = ["current", "first-estimate", "observability-constrained", "ideal"]
    done = slamviz("consistency", "loop", "--runs", "4", "--steps", "40", "--workers", "2", "--update", "batch",
                   "--pose-sigmas", "0.02,0.02,0.02", "--jacobians", ",".join(choices), "--json", "--save", str(out),
                   timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["runs"] == 4 and list(report["by_jacobians"]) == choices
    for choice in choices:
        nees = report["by_jacobians"][choice]["nees"]
        rows = [(s, r["Scalars:scalars"][0]) for s, r in rrd.rows(out, f"consistency/nees/{choice}") if s is not None]
        np.testing.assert_allclose([v for _, v in rows], np.array(nees["mean_per_step"]) / 3, rtol=1e-12)
        assert report["by_jacobians"][choice]["nis"]["dof"] == report["by_jacobians"]["current"]["nis"]["dof"]
    means = {c: report["by_jacobians"][c]["nees"]["mean_per_step"] for c in choices}
    assert means["first-estimate"] != means["current"] and means["observability-constrained"] != means["first-estimate"]
    title = next(name for name in rrd.plot_ranges(out) if name.startswith("Average pose NEES"))
    assert all(f"{colour} {c}" in title for c, colour in zip(choices, ["cyan", "orange", "green", "white"]))
