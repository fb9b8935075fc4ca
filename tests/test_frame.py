"""The world views' final frame: the estimate and the truth, the dead reckoning where it stays
near, at a figure's aspect (Victoria Park's dead reckoning ran off the frame, its y numbers mid-plot)."""

from __future__ import annotations

import numpy as np

from slamviz.sinks.rerun.world import DEAD_RECKONING_SHARE, VIEW_ASPECT, Seen, with_margin


def seen(points, reckoned=None) -> Seen:
    out = Seen()
    out.widen(np.asarray(points, dtype=np.float64))
    if reckoned is not None:
        points = np.asarray(reckoned, dtype=np.float64)
        out.reckoned = np.stack([points.min(axis=0), points.max(axis=0)], axis=1)
    return out


def holds(frame, points) -> bool:
    points = np.asarray(points)
    return bool(((frame[:, 0] <= points) & (points <= frame[:, 1])).all())


def aspect(frame) -> float:
    return float((frame[0, 1] - frame[0, 0]) / (frame[1, 1] - frame[1, 0]))


def test_a_tall_or_a_wide_extent_is_framed_at_the_views_aspect_about_its_middle():
    for points in ([[0, 0], [10, 100]], [[0, 0], [300, 10]]):
        frame = seen(points).frame()
        assert np.isclose(aspect(frame), VIEW_ASPECT)
        assert holds(frame, with_margin(np.array(points, dtype=float).T).T)  # the margin is kept whole
        np.testing.assert_allclose(frame.mean(axis=1), np.mean(points, axis=0))


def test_a_dead_reckoning_near_the_estimate_is_in_the_frame_and_a_far_one_is_not():
    estimate = [[-50, 0], [250, 250]]  # Victoria Park's map, about
    near = [[-150, -120], [200, 100]]  # its dead reckoning: off the estimate's frame, within twice its span
    far = [[-5000, 0], [100, 100]]  # a drift of kilometres would shrink the map to a dot
    assert not holds(seen(estimate).frame(), near)
    assert holds(seen(estimate, near).frame(), near)
    frame = seen(estimate, far).frame()
    assert not holds(frame, far) and np.allclose(frame, seen(estimate).frame())
    assert DEAD_RECKONING_SHARE * 300 < 5100  # the far one is beyond the share


def test_nothing_seen_gives_no_frame_and_non_finite_points_are_ignored():
    assert Seen().frame() is None
    frame = seen([[0, 0], [np.nan, 5], [10, np.inf], [10, 10]]).frame()
    assert holds(frame, [[0, 0], [10, 10]]) and np.isfinite(frame).all()


def test_a_lone_pose_keeps_a_dead_reckoning_that_stays_near_it():
    """One pose (no landmarks yet) has an extent of span 0: the dead reckoning a metre away was dropped."""
    frame = seen([[0.0, 0.0]], [[0.0, 0.0], [1.0, 0.5]]).frame()
    assert holds(frame, [[0.0, 0.0], [1.0, 0.5]])
