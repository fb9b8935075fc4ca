"""Range-only data from the command line: play records range rings, eval reports the beacons,
association without ids is refused in one line (when gtsam's wheel brings the Plaza data)."""

from __future__ import annotations

import numpy as np
import pytest
import rrd
from inprocess import one_line_error, run_cli, strict_json

pytest.importorskip("gtsam", reason="the Plaza data comes with gtsam's wheel")


def test_eval_reports_every_beacon_against_its_truth(capsys):
    code, out, err = run_cli(capsys, "eval", "plaza2", "--json")
    assert code == 0, err
    report = strict_json(out)
    assert sorted(report["landmark_ids"]) == [0, 1, 5, 6]
    assert report["sigmas"] is None  # each record carries its noise: the filter's sigmas did not apply


def test_association_without_ids_is_refused_in_one_line(capsys):
    one_line_error(*run_cli(capsys, "eval", "plaza2", "--association", "nn"),
                   "--association nn needs a sensor one observation of which fixes a landmark")


@pytest.mark.slow  # records all 5,907 steps of plaza2: about 40 s on 2 cores
def test_play_draws_each_range_as_a_ring_around_the_robot(capsys, tmp_path):
    out = tmp_path / "p.rrd"
    code, _, err = run_cli(capsys, "play", "plaza2", "--save", out)
    assert code == 0, err
    rings = [row for step, row in rrd.rows(out, "world/measurements") if step is not None]
    assert rings
    strip = rrd.strips(rings[len(rings) // 2])[0]
    radius = np.hypot(*(strip - strip[:-1].mean(axis=0)).T)
    assert len(strip) > 32 and np.ptp(radius) < 1e-6 * radius.mean()  # a circle, not a ray
