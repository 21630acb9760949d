"""The branch-and-bound correlative search (coopslam.kernels.branchbound): it returns exactly the
exhaustive search's optimum, its kernels agree with their NumPy twins, and the matcher built on it finds
a scan's pose far from the guess."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.kernels.branchbound import (angular_step, branch_bound_search, brute_force_search, heading_offsets,
                                          pooled_grids)
from coopslam.kernels.correlative import correlative_scores, likelihood_grid
from coopslam.kernels.reference import (angular_step_value, branch_bound_search_dense, brute_force_search_dense,
                                        heading_offsets_dense, pooled_grids_dense)
from coopslam.mapping.grid import MapSet
from coopslam.matching.correlative import FastCorrelativeMatcher
from coopslam.se2 import compose
from tests.synthetic import LOGODDS, MAP, SENSOR, scan_at


def _case(rng, ties=False):
    """A random small search: grid (smooth, or quantized so that scores tie), origin, scan, centre,
    window half widths, headings, min_score, depth. ``ties``: a binary grid and 1-3 endpoints, so that
    the optimum is mostly shared by several poses."""
    h, w = rng.integers(6, 36, 2)
    grid = rng.random((h, w)) ** 3
    if ties:
        grid = (rng.random((h, w)) < 0.3).astype(np.float64)
    elif rng.random() < 0.4:
        grid = np.round(grid * 3) / 3  # few levels: many exactly equal scores, the tie rule decides
    res = 0.1
    origin = rng.uniform(-2.0, 2.0, 2)
    pts = rng.uniform(-1.2, 1.2, (int(rng.integers(1, 4 if ties else 25)), 2))
    # centres near the grid's middle or its edge: some blocks and endpoints fall off the grid
    center = np.array([origin[0] + rng.uniform(0.0, w * res), origin[1] + rng.uniform(0.0, h * res),
                       rng.uniform(-np.pi, np.pi)])
    half_x, half_y = (int(v) for v in rng.integers(0, 7, 2))
    thetas = np.sort(rng.uniform(-0.4, 0.4, int(rng.integers(1, 6))))
    min_score = float(rng.choice([-np.inf, 0.0, rng.uniform(0.0, 0.5)]))
    return grid, origin, res, pts, center, half_x, half_y, thetas, min_score, int(rng.integers(0, 5))


def _same(a, b):
    """Same pose and score, bit for bit (NaN pose and -inf score for none)."""
    return np.array_equal(a[0], b[0], equal_nan=True) and a[1] == b[1]


def test_pooled_grids_match_twin():
    rng = np.random.default_rng(11)
    for shape, depth in (((1, 1), 0), ((7, 5), 1), ((13, 22), 3), ((9, 30), 4)):
        grid = rng.random(shape)
        got = pooled_grids(grid, depth)
        p = (1 << depth) - 1
        assert got.shape == (depth + 1, shape[0] + p, shape[1] + p) and got.dtype == np.float64
        np.testing.assert_array_equal(got, pooled_grids_dense(grid, depth))
        np.testing.assert_array_equal(got[0, p:, p:], grid)
        assert np.all(np.diff(got, axis=0) >= 0.0)  # a block holds the blocks it starts with


def test_pooled_grid_cell_is_its_block_max():
    grid = np.zeros((8, 8))
    grid[5, 2] = 0.7
    st = pooled_grids(grid, 2)  # P = 3: cell (y, x) stored at (y + 3, x + 3)
    lvl = st[2]
    ys, xs = np.nonzero(lvl == 0.7)
    # the 4 x 4 blocks starting at rows 2..5 and columns -1..2 hold cell (5, 2)
    assert set(ys - 3) == {2, 3, 4, 5} and set(xs - 3) == {-1, 0, 1, 2} and lvl.sum() == pytest.approx(16 * 0.7)


def _near_bar(grid, origin, res, pts, center, hx, hy, thetas, bar):
    """Whether a pose of the window scores within rounding of ``bar``: there the twin's pairwise sums
    may fall on the other side of it."""
    h = max(hx, hy)
    sc = correlative_scores(grid, origin, res, pts, center, h, thetas)[:, h - hy: h + hy + 1, h - hx: h + hx + 1]
    return bool(np.any(np.abs(sc - bar) < 1e-12))


@pytest.mark.parametrize("seed", range(3))
def test_rivals_are_the_brute_force_ones(seed):
    """Asked for a rival (a pose beyond a radius scoring nearly as high), branch and bound still returns
    the exhaustive optimum, says what the exhaustive check says, and its twin agrees (node counts too);
    both answers occur."""
    rng = np.random.default_rng(300 + seed)
    answers = set()
    for _ in range(60):
        grid, origin, res, pts, center, hx, hy, thetas, ms, depth = _case(rng, ties=rng.random() < 0.3)
        ratio = float(rng.choice([0.5, 0.8, 0.95, 1.0]))
        r2 = int(rng.integers(0, 10))
        stack = pooled_grids(grid, depth)
        bb = branch_bound_search(stack, origin, res, pts, center, hx, hy, thetas, ms, ratio, r2)
        bf = brute_force_search(grid, origin, res, pts, center, hx, hy, thetas, ms, ratio, r2)
        assert _same(bb, bf) and bb[3] == bf[3], (bb, bf)
        # the optimum does not depend on the rival asked for
        assert _same(bb, branch_bound_search(stack, origin, res, pts, center, hx, hy, thetas, ms))
        tw = branch_bound_search_dense(stack, origin, res, pts, center, hx, hy, thetas, ms, ratio, r2)
        assert _same(bb, tw) and bb[2] == tw[2] and bb[3] == tw[3]
        dense = brute_force_search_dense(grid, origin, res, pts, center, hx, hy, thetas, ms, ratio, r2)
        assert dense[3] == bf[3] or _near_bar(grid, origin, res, pts, center, hx, hy, thetas, bf[1] * ratio)
        if np.isfinite(bb[1]):
            answers.add(bool(bb[3]))
    assert answers == {True, False}


def test_a_rival_is_a_second_peak_beyond_the_radius():
    """Two equal peaks 6 cells apart: each is the other's rival beyond 5 cells, not beyond 6; a peak at
    80 % of the first is one at ratio 0.8, not at 0.9."""
    pts = np.zeros((1, 2))
    center = np.array([2.05, 2.05, 0.0])  # cell (20, 20)
    for second, ratio, radius2, want in ((1.0, 0.9, 25, True), (1.0, 0.9, 36, False), (0.8, 0.8, 25, True),
                                         (0.8, 0.9, 25, False)):
        grid = np.zeros((40, 40))
        grid[20, 20], grid[20, 26] = 1.0, second
        for depth in (0, 2, 3):
            pose, score, _, rival = branch_bound_search(pooled_grids(grid, depth), np.zeros(2), 0.1, pts, center, 8, 8,
                                                        np.zeros(1), 0.5, ratio, radius2)
            np.testing.assert_allclose(pose, center, atol=1e-12)
            assert score == 1.0 and rival == want, (second, ratio, radius2, depth)


@pytest.mark.parametrize("seed", range(4))
def test_branch_bound_is_the_brute_force_optimum(seed):
    rng = np.random.default_rng(100 + seed)
    found = 0
    for _ in range(60):
        grid, origin, res, pts, center, hx, hy, thetas, ms, depth = _case(rng)
        bb = branch_bound_search(pooled_grids(grid, depth), origin, res, pts, center, hx, hy, thetas, ms)
        bf = brute_force_search(grid, origin, res, pts, center, hx, hy, thetas, ms)
        assert _same(bb, bf), (bb, bf)
        assert bf[2] == len(thetas) * (2 * hx + 1) * (2 * hy + 1)
        found += np.isfinite(bb[1])
    assert found > 30  # most cases have a result: the comparison is not only of sentinels


def test_branch_bound_breaks_ties_as_the_brute_force():
    rng = np.random.default_rng(400)
    shared = 0
    for _ in range(150):
        grid, origin, res, pts, center, hx, hy, thetas, ms, depth = _case(rng, ties=True)
        bb = branch_bound_search(pooled_grids(grid, depth), origin, res, pts, center, hx, hy, thetas, ms)
        bf = brute_force_search(grid, origin, res, pts, center, hx, hy, thetas, ms)
        assert _same(bb, bf), (bb, bf)
        h = max(hx, hy)
        sc = correlative_scores(grid, origin, res, pts, center, h, thetas)[:, h - hy: h + hy + 1, h - hx: h + hx + 1]
        shared += np.isfinite(bf[1]) and np.count_nonzero(sc == bf[1]) > 1
    assert shared > 75  # most optima are shared: the tie rule was exercised


def test_brute_force_is_the_best_of_the_scores():
    """The reference itself: its score is the maximum of correlative_scores, and its pose is the one the
    tie rule picks among the poses scoring that (nearest the centre, then the lowest heading index)."""
    rng = np.random.default_rng(8)
    grid = np.round(rng.random((30, 30)) * 2) / 2
    origin, res = np.zeros(2), 0.1
    pts = rng.uniform(-1.0, 1.0, (6, 2))
    center = np.array([1.5, 1.5, 0.2])
    thetas = np.array([-0.2, 0.0, 0.2])
    sc = correlative_scores(grid, origin, res, pts, center, 4, thetas)
    pose, score, nodes, _ = brute_force_search(grid, origin, res, pts, center, 4, 4, thetas, 0.0)
    assert score == sc.max() and nodes == sc.size
    t, j, i = np.nonzero(sc == sc.max())
    d2 = (i - 4) ** 2 + (j - 4) ** 2
    k = np.lexsort((i, j, t, d2))[0]
    np.testing.assert_array_equal(pose, [center[0] + (i[k] - 4) * res, center[1] + (j[k] - 4) * res,
                                         center[2] + thetas[t[k]]])


def test_ties_go_to_the_centre_then_the_first_heading():
    grid = np.ones((40, 40))  # flat: every pose scores 1
    pts = np.array([[0.3, 0.1], [-0.2, 0.4]])
    center = np.array([2.0, 2.0, 0.5])
    thetas = np.array([0.1, -0.1, 0.0])
    for depth in (0, 2, 3):
        pose, score, _, _ = branch_bound_search(pooled_grids(grid, depth), np.zeros(2), 0.1, pts, center, 5, 5, thetas,
                                             0.0)
        np.testing.assert_array_equal(pose, [2.0, 2.0, 0.6])
        assert score == 1.0
    # two equal peaks: the one nearer the centre wins whichever comes first in the search
    grid = np.zeros((40, 40))
    pts = np.zeros((1, 2))
    center = np.array([2.05, 2.05, 0.0])  # cell (20, 20)
    grid[20, 23] = grid[18, 20] = 1.0  # 3 cells right, 2 cells down
    pose, score, _, _ = branch_bound_search(pooled_grids(grid, 3), np.zeros(2), 0.1, pts, center, 6, 6, np.zeros(1), 0.0)
    np.testing.assert_allclose(pose, [2.05, 1.85, 0.0], atol=1e-12)
    # equally near: the lowest dy, then the lowest dx
    for peaks, want in ((((3, 0), (0, 3)), (3, 0)), (((3, 0), (-3, 0)), (-3, 0)), (((0, 3), (3, 0), (-3, 0)), (-3, 0)),
                        (((0, -3), (0, 3)), (0, -3))):
        grid = np.zeros((40, 40))
        for dx, dy in peaks:
            grid[20 + dy, 20 + dx] = 1.0
        for depth in (0, 1, 2, 3):
            pose, _, _, _ = branch_bound_search(pooled_grids(grid, depth), np.zeros(2), 0.1, pts, center, 6, 6,
                                             np.zeros(1), 0.0)
            np.testing.assert_allclose(pose[:2], center[:2] + 0.1 * np.array(want), atol=1e-12)


@pytest.mark.parametrize("seed", range(2))
def test_branch_bound_matches_twin(seed):
    rng = np.random.default_rng(200 + seed)
    for _ in range(25):
        grid, origin, res, pts, center, hx, hy, thetas, ms, depth = _case(rng)
        st = pooled_grids(grid, depth)
        got = branch_bound_search(st, origin, res, pts, center, hx, hy, thetas, ms)
        want = branch_bound_search_dense(st, origin, res, pts, center, hx, hy, thetas, ms)
        assert _same(got, want) and got[2] == want[2], (got, want)  # the same blocks, in the same order


def test_brute_force_matches_twin():
    rng = np.random.default_rng(300)
    for _ in range(20):
        grid, origin, res, pts, center, hx, hy, thetas, ms, _ = _case(rng)
        got = brute_force_search(grid, origin, res, pts, center, hx, hy, thetas, ms)
        want = brute_force_search_dense(grid, origin, res, pts, center, hx, hy, thetas, ms)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[2] == want[2]
        assert got[1] == pytest.approx(want[1], rel=0, abs=1e-12)  # the twin's scores are summed pairwise


def test_min_score_none_reaches_it():
    rng = np.random.default_rng(4)
    grid = rng.random((20, 20)) * 0.5  # every score is below 0.5
    pts = rng.uniform(-0.5, 0.5, (10, 2))
    center = np.array([1.0, 1.0, 0.0])
    thetas = np.linspace(-0.1, 0.1, 3)
    st = pooled_grids(grid, 2)
    for search, g in ((branch_bound_search, st), (brute_force_search, grid), (branch_bound_search_dense, st),
                      (brute_force_search_dense, grid)):
        pose, score, _, rival = search(g, np.zeros(2), 0.1, pts, center, 3, 3, thetas, 0.5, 0.5, 0)
        assert np.all(np.isnan(pose)) and score == -np.inf and not rival
    # reaching min_score is enough: the optimum itself as min_score is still found
    _, best, _, _ = brute_force_search(grid, np.zeros(2), 0.1, pts, center, 3, 3, thetas, 0.0)
    pose, score, _, _ = branch_bound_search(st, np.zeros(2), 0.1, pts, center, 3, 3, thetas, best)
    assert score == best and np.all(np.isfinite(pose))
    # no endpoints: no result
    pose, score, nodes, rival = branch_bound_search(st, np.zeros(2), 0.1, pts[:0], center, 3, 3, thetas, 0.0, 0.9, 4)
    assert score == -np.inf and nodes == 0 and not rival


def test_heading_helpers():
    for r, res in ((10.0, 0.05), (0.3, 0.05), (0.01, 0.05)):
        assert angular_step(r, res) == angular_step_value(r, res)
    step = angular_step(10.0, 0.05)
    assert 2.0 * 10.0 * np.sin(step / 2.0) == pytest.approx(0.05)  # the farthest endpoint moves one cell
    th = heading_offsets(np.radians(30.0), step)
    np.testing.assert_array_equal(th, heading_offsets_dense(np.radians(30.0), step))
    assert -th[0] == th[-1] == pytest.approx(np.radians(30.0)) and th[len(th) // 2] == 0.0
    assert np.all(np.diff(th) <= step + 1e-15) and np.diff(th).max() > 0.9 * step
    np.testing.assert_array_equal(heading_offsets(0.0, step), [0.0])


def _room(pose):
    maps = MapSet(1, MAP.resolution, MAP.tile_size)
    pts, hit = scan_at(pose, n_beams=360, usable_range=6.0)
    maps.prepare(pose[None, :], SENSOR, pts)
    maps.insert(0, pose, SENSOR, pts, hit, *LOGODDS, 0.0)
    lo, origin = maps.dense(0, 0)
    return lo > 0.0, np.array(origin)


def test_room_branch_bound_is_the_brute_force_optimum():
    occ, origin = _room(np.array([-1.9, 0.8, 0.2]))
    sig = 0.1 / MAP.resolution
    grid = likelihood_grid(occ, int(np.ceil(3 * sig)), sig)
    truth = np.array([-1.5, 0.6, -0.3])  # another pose in the same room
    pts, hit = scan_at(truth, n_beams=180, usable_range=6.0)
    guess = compose(truth, np.array([0.3, -0.25, 0.2]))
    thetas = np.arange(-30, 31) * 0.01
    bf = brute_force_search(grid, origin, MAP.resolution, pts[hit], guess, 12, 12, thetas, 0.0)
    for depth in (1, 3, 5):
        bb = branch_bound_search(pooled_grids(grid, depth), origin, MAP.resolution, pts[hit], guess, 12, 12, thetas,
                                 0.0)
        assert _same(bb, bf)
        if depth >= 3:
            assert bb[2] < bf[2] / 10  # it scored a fraction of the window
    # and the optimum is the truth (to within a cell and a heading step)
    d = bf[0] - truth
    assert np.hypot(d[0], d[1]) < 0.06 and abs(d[2]) < 0.015


def test_matcher_finds_the_scan_far_from_the_guess():
    occ, origin = _room(np.array([-1.9, 0.8, 0.2]))
    matcher = FastCorrelativeMatcher.from_occupancy(occ, origin, MAP.resolution, sigma=0.1, depth=5)
    truth = np.array([-1.2, 0.3, 0.4])
    pts, hit = scan_at(truth, n_beams=180, usable_range=6.0)
    guess = compose(truth, np.array([-0.6, 0.5, -0.35]))  # 0.8 m and 20 degrees off
    res = matcher.match(pts[hit], guess, 1.0, np.radians(30.0), min_score=0.5)
    assert res is not None and res.score > 0.8
    assert np.hypot(*(res.pose[:2] - truth[:2])) < 0.06 and abs(res.pose[2] - truth[2]) < 0.02
    n_brute = (2 * 20 + 1) ** 2 * len(matcher.headings(pts[hit], np.radians(30.0)))
    assert res.nodes < n_brute / 20
    assert matcher.match(pts[hit], guess, 1.0, np.radians(30.0), min_score=0.99) is None
