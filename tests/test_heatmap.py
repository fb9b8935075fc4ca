"""Heatmap pooling keeps each block's entry of largest magnitude, with its sign."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from slamviz.sinks.rerun.heatmap import LIMIT, compact, correlation, covariance, pooled
from slamviz.sinks.rerun.heatmap_view import colors


def groups(n: int, head: int, width: int) -> list[slice]:
    """The blocks ``pooled(M, head, width)`` reduces, written out: the head, then every width."""
    return [slice(0, head), *(slice(s, min(s + width, n)) for s in range(head, n, width))]


def test_pooling_keeps_the_max_abs_entry_of_each_block_of_whole_landmarks():
    """The pose's 3 states one cell, then b = 2 landmarks (4 states) a cell, the last one partial
    (the old pooling ran blocks of states from 0, mixing one landmark's y with the next's x)."""
    rng = np.random.default_rng(4)
    n = 3 + 2 * 601  # 601 landmarks: 300 cells of two and a last of one
    M = rng.normal(size=(n, n))
    M[700, 5] = -50.0  # a strong negative entry must survive as itself
    small = pooled(M, 3, 4)
    blocks = groups(n, 3, 4)
    assert small.shape == (len(blocks), len(blocks)) == (302, 302)
    for i, j in [(0, 0), (0, 5), (233, 1), (301, 301), (301, 0), ((700 - 3) // 4 + 1, (5 - 3) // 4 + 1)]:
        block = M[blocks[i], blocks[j]]
        assert small[i, j] == block.flat[np.abs(block).argmax()], (i, j)
    assert small[(700 - 3) // 4 + 1, 1] == -50.0


def test_a_pooled_matrix_pools_again_by_its_cells_and_a_positive_tie_wins():
    M = np.zeros((7, 7))
    M[1:3, 1:3] = [[2.0, -2.0], [0.5, 1.0]]  # a +-2 tie in the first cell after the head
    M[6, 6] = -9.0
    again = pooled(M, 1, 2)
    assert again.shape == (4, 4) and again[1, 1] == 2.0 and again[3, 3] == -9.0 and again[0, 0] == 0.0


def test_small_matrices_pass_through_and_float16_only_where_safe():
    from slamviz.sinks.rerun.heatmap import heatmap, pooling

    M = np.arange(16.0).reshape(4, 4)
    assert pooling(4) == 0 and heatmap(M, 0) is M
    assert compact(M).dtype == np.float16
    assert compact(M * 1e-6).dtype == np.float32  # float16 would flush these to zero
    np.testing.assert_allclose(compact(M).astype(float), M, rtol=1e-3)


def test_what_is_logged_is_exact_when_small_and_pooled_by_landmarks_when_large():
    from slamviz.sinks.rerun.heatmap import LIMIT, heatmap, pooling

    small = np.random.default_rng(1).normal(size=(LIMIT, LIMIT))
    assert pooling(LIMIT) == 0 and heatmap(small, 0).dtype == np.float64 and np.array_equal(heatmap(small, 0), small)
    n = 3 + 2 * 2000  # 2000 landmarks: 4 a cell leave 500 cells and the pose's
    assert pooling(n) == 4
    logged = heatmap(np.random.default_rng(2).normal(size=(n, n)), pooling(n))
    assert logged.shape == (501, 501) and logged.shape[0] <= LIMIT and logged.dtype == np.float16


@pytest.mark.filterwarnings("error")  # a RuntimeWarning of slamviz's own would reach a student's stderr
def test_a_state_without_variance_correlates_with_nothing_and_warns_nothing():
    P = np.array([[4.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 1.0]])  # a student's P: y never uncertain
    rho = correlation(P)
    assert np.array_equal(rho[1], np.zeros(3)) and np.array_equal(rho[:, 1], np.zeros(3))
    assert rho[0, 2] == rho[2, 0] == 1.0 / (2.0 * 1.0) and rho[0, 0] == rho[2, 2] == 1.0
    assert colors(rho).dtype == np.uint8


def test_correlation_in_place_is_the_one_in_a_new_array():
    A = np.random.default_rng(4).normal(size=(9, 9))
    P = A @ A.T
    expected = P / np.sqrt(np.outer(np.diag(P), np.diag(P)))
    np.testing.assert_allclose(correlation(P), expected, rtol=1e-12)
    copy = P.copy()
    assert correlation(copy, out=copy) is copy
    np.testing.assert_allclose(copy, expected, rtol=1e-12)


def test_the_heatmaps_read_p_itself_when_small_and_a_float32_copy_beyond_the_limit():
    from slamviz.core.filters import EkfSlam, FilterConfig
    from slamviz.core.records import measurement
    from slamviz.core.steps import StateSnapshot

    k = (LIMIT - 3) // 2 + 1  # one landmark past the limit
    rng = np.random.default_rng(5)
    engine = EkfSlam(FilterConfig())
    z = np.column_stack([rng.uniform(1, 20, k), rng.uniform(-np.pi, np.pi, k)])
    engine.initialise(measurement(tuple(range(k)), z, 1))
    drawn = covariance(engine)  # StoresLower: from the lower triangle
    assert len(drawn) > LIMIT and drawn.dtype == np.float32 and drawn.flags.writeable
    np.testing.assert_array_equal(drawn, engine.P.astype(np.float32))
    snapshot = StateSnapshot(engine.x, engine.P, engine.landmark_ids)  # no lower triangle: P, then a copy
    np.testing.assert_array_equal(covariance(snapshot), drawn)
    small = StateSnapshot(engine.x[:5], engine.P[:5, :5], engine.landmark_ids[:1])
    assert covariance(small) is small.P


def test_the_compressed_form_gathers_its_heatmaps_p_straight_into_float32():
    """Its P is gathered from its parts: 800 MB of float64 for 5000 landmarks, then a copy, took
    most of a city recording's heatmaps; gathered as float32 it is the same numbers, rounded once."""
    from slamviz.core.filters import FilterConfig, Region
    from slamviz.core.filters.compressed import CompressedEkf
    from slamviz.core.records import measurement

    k = (LIMIT - 3) // 2 + 1
    rng = np.random.default_rng(6)
    engine = CompressedEkf(FilterConfig(form="compressed", region=Region()))
    z = np.column_stack([rng.uniform(-np.pi, np.pi, k), rng.uniform(1, 40, k)])  # (bearing, range): A and B
    engine.initialise(measurement(tuple(range(k)), z, 1))
    assert 0 < len(engine.a_ids) < k
    drawn = covariance(engine)
    assert drawn.dtype == np.float32
    np.testing.assert_array_equal(drawn, engine.P.astype(np.float32))


def logged_heatmap(M, names, log_scale, at_least=0.0):
    """What ``log_heatmap`` logs: {entity: archetype}."""
    from slamviz.sinks.rerun.heatmap_view import Immediate, log_heatmap

    logged = {}
    log_heatmap(Immediate(logged.__setitem__), "P", M, names, 0, "P (signed log scale)",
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
    520 px; measured on a rendered figure: 10 px a character plus 10 px of chip, 20 px tall), is
    clear of the next one's on both axes."""
    from slamviz.sinks.rerun.heatmap import heatmap, pooling
    from slamviz.sinks.rerun.heatmap_view import SIDE, Immediate, log_heatmap

    n = 3 + 2 * landmarks
    names = ["x", "y", "theta", *(f"L{j}.{a}" for j in range(1000, 1000 + 7 * landmarks, 7) for a in "xy")]
    logged = {}
    log_heatmap(Immediate(logged.__setitem__), "P", heatmap(np.eye(n), pooling(n)), names,
                pooling(n), "P", False, {})
    unit_px = 520 / SIDE
    for part, axis, size in (("rows", 1, lambda text: 20.0), ("columns", 0, lambda text: 10.0 * len(text) + 10.0)):
        points = logged[f"heatmaps/P/{part}"]
        text = points.labels.as_arrow_array().to_pylist()
        at = label_centres(points)[:, axis] * unit_px
        assert len(text) >= min(6, landmarks)  # still named
        order = np.argsort(at)
        for a, b in itertools.pairwise(order):
            assert at[b] - at[a] >= (size(text[a]) + size(text[b])) / 2, (part, text[a], text[b])


def test_a_heatmap_too_fine_to_read_is_drawn_by_whole_landmarks_at_three_pixels_a_cell_or_more():
    """Victoria Park's 305 states were drawn at 1.7 px a cell: x and y correlations of opposite
    signs side by side, which any smaller display blends to green, a colour not on the bar. Past
    MAX_CELLS a side each drawn cell is whole landmarks, its colour the block's largest |entry|."""
    from slamviz.sinks.rerun.heatmap import heatmap, pooling
    from slamviz.sinks.rerun.heatmap_view import MAX_CELLS, SIDE_PX, colors, drawable

    n = 3 + 2 * 151
    checker = np.fromfunction(lambda i, j: np.where((i + j) % 2, -0.9, 0.9), (n, n))  # x/y of opposite signs
    drawn, per_cell = drawable(checker, 0)
    assert per_cell == 1 and len(drawn) == 152 and SIDE_PX / len(drawn) >= 3.0
    assert (drawn[1:, 1:] == 0.9).all()  # each landmark's 2 x 2 block one cell: no checkerboard left
    n = 3 + 2 * 2000
    logged = heatmap(np.eye(n), pooling(n))
    drawn, per_cell = drawable(logged, pooling(n))
    assert len(drawn) <= MAX_CELLS and per_cell == pooling(n) * -(-(len(logged) - 1) // (MAX_CELLS - 1))
    assert np.diagonal(drawn).min() == 1.0 and colors(drawn).shape == (len(drawn), len(drawn), 3)
