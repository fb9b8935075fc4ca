"""Landmark names in the world views (``sinks.rerun.names``): beside their ellipses, never on one,
never on each other, and fewer of them where the map is crowded."""

from __future__ import annotations

import numpy as np

from slamviz.sinks.rerun import names
from slamviz.sinks.rerun.names import DROP, extents, name_box, name_boxes, place


def boxes(points, labels, span):
    """The name boxes of placed names: their points less Rerun's drop, with their half sides."""
    centres = np.asarray(points) - [0.0, DROP * span]
    halves = np.array([name_box(label, span) for label in labels])
    return np.hstack([centres - halves, centres + halves])


def overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def test_extents_are_the_ellipses_bounding_boxes():
    """From each landmark's (P_xx, P_yy), as P's diagonal holds them: 3 sigma: 3 * 2, 3 * 3."""
    np.testing.assert_allclose(extents(np.array([4.0, 9.0, 1.0, 0.25]), 3.0), [[6.0, 9.0], [3.0, 1.5]])


def test_names_sit_beside_their_ellipses_and_apart():
    rng = np.random.default_rng(0)
    means = rng.uniform(0, 30, size=(40, 2))
    half = rng.uniform(0.1, 1.0, size=(40, 2))
    labels = [f"L{j}" for j in range(40)]
    points, kept = place(means, half, labels, span=30.0)
    assert 0 < len(kept) <= 40
    placed = boxes(points, kept, 30.0)
    for a in range(len(kept)):
        for b in range(a + 1, len(kept)):
            assert not overlap(placed[a], placed[b]), (kept[a], kept[b])
        j = labels.index(kept[a])
        own = np.r_[means[j] - half[j], means[j] + half[j]]
        assert not overlap(placed[a], own), kept[a]  # never on its own ellipse


def test_a_crowded_map_shows_fewer_names_not_a_carpet():
    means = np.c_[np.linspace(0, 3, 60), np.zeros(60)]  # 60 landmarks along 3 m of a 30 m world
    points, kept = place(means, np.full((60, 2), 0.05), [f"L{j}" for j in range(60)], span=30.0)
    assert len(kept) < 20
    placed = boxes(points, kept, 30.0)
    assert not any(overlap(placed[a], placed[b]) for a in range(len(kept)) for b in range(a + 1, len(kept)))


def test_a_lone_landmark_is_named_to_its_right():
    points, kept = place([[5.0, 5.0]], [[1.0, 0.5]], ["L0"], span=20.0)
    assert kept == ["L0"]
    (x, y), = points
    assert x > 5.0 + 1.0 and abs(y - DROP * 20.0 - 5.0) < 1e-12


def test_names_of_some_landmarks_cover_none_of_the_others():
    """A big map names only the landmarks just observed; the unnamed ones' means stay uncovered."""
    rng = np.random.default_rng(2)
    named, unnamed = rng.uniform(0, 30, size=(20, 2)), rng.uniform(0, 30, size=(400, 2))
    half = np.full((20, 2), 0.2)
    points, kept = place(named, half, [f"L{j}" for j in range(20)], span=30.0, others=unnamed)
    assert kept, "a 30 m map with 420 landmarks still has room for some names"
    for box in boxes(points, kept, 30.0):
        inside = (box[0] <= unnamed[:, 0]) & (unnamed[:, 0] <= box[2]) & (box[1] <= unnamed[:, 1]) & (unnamed[:, 1] <= box[3])
        assert not inside.any()
    free, _ = place(named, half, [f"L{j}" for j in range(20)], span=30.0)
    assert len(free) > len(kept)  # without the others, names would have sat on some of them


def test_name_boxes_are_the_boxes_place_tested():
    points, kept = place([[5.0, 5.0], [12.0, 5.0]], [[1.0, 0.5], [0.5, 0.5]], ["L0", "L17"], span=20.0)
    np.testing.assert_allclose(name_boxes(points, kept, 20.0), boxes(points, kept, 20.0))


def test_names_keep_off_the_names_already_drawn():
    """The estimates' names keep off the truth's (drawn first, static): one map's L3 beside the
    truth's T3 box is moved to another side, or left out, never drawn over it."""
    means, half = np.array([[5.0, 5.0]]), np.array([[1.0, 0.5]])
    alone, _ = place(means, half, ["L3"], span=20.0)
    taken = boxes(alone, ["L3"], 20.0)  # a truth name exactly where L3 would go first
    moved, kept = place(means, half, ["L3"], span=20.0, taken=taken)
    assert kept == ["L3"] and not overlap(boxes(moved, kept, 20.0)[0], taken[0])
    assert moved[0][0] < alone[0][0]  # the next side: left of the ellipse, not right


def test_the_truth_names_far_from_the_candidates_are_skipped_without_changing_a_placement(monkeypatch):
    """``place`` tests its candidates only against the truth's boxes near them (``_meeting``):
    in random crowded scenes the names and points are those of testing every truth box."""
    rng = np.random.default_rng(3)
    span = 60.0
    scenes = []
    for _ in range(30):
        means = rng.uniform(20, 30, (15, 2))
        half = rng.uniform(0.0, 1.0, (15, 2))
        truth = rng.uniform(0, 60, (400, 2))
        taken = name_boxes(truth, [f"T{j}" for j in range(400)], span)
        scenes.append((means, half, [f"L{j}" for j in range(15)], taken))
    skipping = [place(m, h, labels, span, taken=t) for m, h, labels, t in scenes]
    monkeypatch.setattr(names, "_meeting", lambda taken, boxes: taken)
    every = [place(m, h, labels, span, taken=t) for m, h, labels, t in scenes]
    assert all(a[1] == b[1] and np.array_equal(a[0], b[0]) for a, b in zip(skipping, every))
    assert len({len(kept) for _, kept in every}) > 1  # the truth's boxes did move names in and out
