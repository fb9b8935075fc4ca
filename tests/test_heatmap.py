"""Heatmap pooling keeps each block's entry of largest magnitude, with its sign."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from slamviz.sinks.rerun.heatmap import compact, correlation, pooled
from slamviz.sinks.rerun.heatmap_view import colors


def test_pooling_keeps_the_max_abs_entry_of_each_block():
    rng = np.random.default_rng(4)
    n, limit = 1203, 512  # blocks of 3, the last one partial
    M = rng.normal(size=(n, n))
    M[700, 5] = -50.0  # a strong negative entry must survive as itself
    small = pooled(M, limit)
    b = 3
    assert small.shape == (401, 401) and small.shape[0] <= limit
    for i, j in [(0, 0), (233, 1), (400, 400), (700 // b, 5 // b)]:
        block = M[i * b : (i + 1) * b, j * b : (j + 1) * b]
        assert small[i, j] == block.flat[np.abs(block).argmax()]
    assert small[700 // b, 5 // b] == -50.0


def test_a_partial_last_block_and_a_negative_maximum_survive():
    rng = np.random.default_rng(5)
    M = rng.uniform(-1, 1, size=(1205, 1205))  # blocks of 3: 401 whole ones and a last of 2
    M[1204, 1204] = -9.0
    M[1203, 0] = 7.0
    small = pooled(M, 512)
    assert small.shape == (402, 402)
    assert small[401, 401] == -9.0 and small[401, 0] == 7.0
    for i, j in [(401, 200), (13, 401), (5, 9)]:
        block = M[i * 3 : (i + 1) * 3, j * 3 : (j + 1) * 3]
        assert small[i, j] == block.flat[np.abs(block).argmax()]


def test_small_matrices_pass_through_and_float16_only_where_safe():
    M = np.arange(16.0).reshape(4, 4)
    assert pooled(M) is M or np.array_equal(pooled(M), M)
    assert compact(M).dtype == np.float16
    assert compact(M * 1e-6).dtype == np.float32  # float16 would flush these to zero
    np.testing.assert_allclose(compact(M).astype(float), M, rtol=1e-3)


def test_what_is_logged_is_exact_when_small_and_pooled_when_large():
    from slamviz.sinks.rerun.heatmap import LIMIT, heatmap

    small = np.random.default_rng(1).normal(size=(LIMIT, LIMIT))
    assert heatmap(small).dtype == np.float64 and np.array_equal(heatmap(small), small)
    large = np.random.default_rng(2).normal(size=(LIMIT + 1, LIMIT + 1))
    logged = heatmap(large)
    assert logged.shape == (257, 257) and logged.dtype == np.float16


@pytest.mark.filterwarnings("error")  # a RuntimeWarning of slamviz's own would reach a student's stderr
def test_a_state_without_variance_correlates_with_nothing_and_warns_nothing():
    P = np.array([[4.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 1.0]])  # a student's P: y never uncertain
    rho = correlation(P)
    assert np.array_equal(rho[1], np.zeros(3)) and np.array_equal(rho[:, 1], np.zeros(3))
    assert rho[0, 2] == rho[2, 0] == 1.0 / (2.0 * 1.0) and rho[0, 0] == rho[2, 2] == 1.0
    assert colors(rho).dtype == np.uint8


def logged_heatmap(M, names, log_scale, at_least=0.0):
    """What ``log_heatmap`` logs: {entity: archetype}."""
    from slamviz.sinks.rerun.heatmap_view import log_heatmap

    logged = {}
    log_heatmap(lambda path, thing: logged.__setitem__(path, thing), "P", M, names, 1, "P (signed log scale)",
                log_scale, {}, at_least)
    return logged


def test_a_difference_within_the_tolerance_is_grey_and_one_beyond_it_is_coloured():
    """A correct student's P - reference P is rounding (1e-15): at full colour it was a checkerboard
    as loud as a wrong one's; with the tolerance as the scale's least top it is the grey of 0."""
    from slamviz.sinks.rerun.heatmap_view import ANCHORS

    noise = np.random.default_rng(0).normal(scale=1e-15, size=(15, 15))
    for M, tolerance, grey in [(noise, 1e-6, True), (noise, 0.0, False), (noise + 1e-3 * np.eye(15), 1e-6, False)]:
        cells = logged_heatmap(M, NAMES, True, tolerance)["heatmaps/P/cells"]
        rgb = np.array(cells.buffer.as_arrow_array().to_pylist()[0], dtype=np.uint8).reshape(15, 15, 3)
        off_grey = np.abs(rgb.astype(int) - ANCHORS[1]).max()
        assert (off_grey <= 2) == grey, (tolerance, off_grey)


def label_centres(points) -> np.ndarray:
    """Where Rerun draws the labels of ``points``: LABEL_DROP below each point (y grows downwards)."""
    from slamviz.sinks.rerun.heatmap_view import LABEL_DROP

    return np.asarray(points.positions.as_arrow_array().to_pylist()) + [0.0, LABEL_DROP]


NAMES = ["x", "y", "theta", *(f"L{j}.{a}" for j in range(6) for a in "xy")]


def test_heatmap_names_sit_on_their_rows_and_above_the_top_row():
    """Row names were half a row low (theta on L0.x's row); column names covered the top row."""
    from slamviz.sinks.rerun.heatmap_view import SIDE

    logged = logged_heatmap(np.eye(15), NAMES, False)
    cell = SIDE / 15
    rows = label_centres(logged["heatmaps/P/rows"])
    middles = np.array([0.5, 1.5, 2.5, *(3 + 2 * j + 1 for j in range(6))]) * cell  # x, y, theta, each landmark's block
    np.testing.assert_allclose(rows[:, 1], middles)
    assert (rows[:, 0] < 0).all()  # left of the cells
    columns = label_centres(logged["heatmaps/P/columns"])
    np.testing.assert_allclose(columns[:, 0], middles)
    assert (columns[:, 1] < -2.0).all()  # above the top row, clear of it


@pytest.mark.parametrize("log_scale", [True, False])
def test_colour_bar_numbers_never_overlap_and_stay_in_the_view(log_scale):
    """The numbers near 0 of the signed log scale (1.6e-05, 0, -1.6e-05) were drawn on each other,
    the bottom one cut, and the "(signed log scale)" caption below the view's bounds."""
    from slamviz.sinks.rerun.heatmap_view import SIDE, TICK_SPACING

    M = np.diag(np.r_[1e-3, 2e-3, 1e-4, np.full(12, 4.0)]) if log_scale else np.eye(15)
    centres = label_centres(logged_heatmap(M, NAMES, log_scale)["heatmaps/P/scale/ticks"])
    ticks, title = centres[:-1], centres[-1]  # the last label: the bar's title under the cells
    assert len(ticks) >= 3 and (np.diff(np.sort(ticks[:, 1])) >= TICK_SPACING - 1e-9).all()
    assert ticks[:, 1].min() >= 0.0 and ticks[:, 1].max() <= SIDE  # each beside the bar, the ends included
    assert SIDE < title[1] <= 1.07 * SIDE  # inside the view's bounds (to 1.1 SIDE), a label's half height to spare


@pytest.mark.parametrize("landmarks", [6, 30, 151, 1000])
def test_no_two_state_names_overlap_at_any_map_size(landmarks):
    """Victoria Park's correlations (151 landmarks) had "pose" under "L5" and column names run
    together ("L140L316L584"). Each name's box, as a figure draws it (the heatmap's SIDE across
    520 px; measured on a rendered figure: 8 px a character plus 10 px of chip, 20 px tall), is
    clear of the next one's on both axes."""
    from slamviz.sinks.rerun.heatmap import heatmap, pooling
    from slamviz.sinks.rerun.heatmap_view import SIDE, log_heatmap

    n = 3 + 2 * landmarks
    names = ["x", "y", "theta", *(f"L{j}.{a}" for j in range(1000, 1000 + 7 * landmarks, 7) for a in "xy")]
    logged = {}
    log_heatmap(lambda path, thing: logged.__setitem__(path, thing), "P", heatmap(np.eye(n)), names,
                pooling(n), "P", False, {})
    unit_px = 520 / SIDE
    for part, axis, size in (("rows", 1, lambda text: 20.0), ("columns", 0, lambda text: 8.0 * len(text) + 10.0)):
        points = logged[f"heatmaps/P/{part}"]
        text = points.labels.as_arrow_array().to_pylist()
        at = label_centres(points)[:, axis] * unit_px
        assert len(text) >= min(6, landmarks)  # still named
        order = np.argsort(at)
        for a, b in itertools.pairwise(order):
            assert at[b] - at[a] >= (size(text[a]) + size(text[b])) / 2, (part, text[a], text[b])


def test_a_heatmap_too_fine_to_read_says_so_under_its_cells():
    """Victoria Park's 305 states at 1.7 px a cell: yellow and cyan side by side read as green, a
    colour not on the bar. The title under the cells says to zoom in; the course's does not."""
    from slamviz.sinks.rerun.heatmap_view import FINE_CELLS

    def title(n):
        ticks = logged_heatmap(np.eye(n), ["x", "y", "theta", *(f"L{j}.{a}" for j in range((n - 3) // 2) for a in "xy")],
                               False)["heatmaps/P/scale/ticks"]
        return ticks.labels.as_arrow_array().to_pylist()[-1]

    assert title(305).endswith(FINE_CELLS) and "zoom in" in title(305)
    assert "zoom" not in title(15) and "zoom" not in title(171)
