"""The rules that keep surfaces where they were seen: the free-space margin of insertion, no-return beams as
free space, PL-ICP's fitted lines along thick surfaces and its limit at the end of a mapped surface."""

from __future__ import annotations

import numpy as np

from coopslam.config import MatcherConfig
from coopslam.kernels.plicp import plicp_match
from coopslam.mapping.grid import MapSet
from coopslam.matching.base import ScanMatcher
from coopslam.types import Scan
from tests.synthetic import LOGODDS, MAP, SENSOR, full_dense, scan_at


def _map(poses, segments, margin=0.0, max_range=20.0, sigma=0.0, seed=5):
    rng = np.random.default_rng(seed)
    scans = [scan_at(p, n_beams=720, max_range=max_range, sigma=sigma, rng=rng, segments=segments) for p in poses]
    maps = MapSet(1, MAP.resolution)
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(p[None, :], SENSOR, pts)
    for p, (pts, hit) in zip(poses, scans):
        maps.insert(0, p, SENSOR, pts, hit, *LOGODDS, margin=margin)
    return maps


def _along(x0, x1, step):
    return [np.array([x, 0.0, 0.0]) for x in np.arange(x0, x1 + 1e-9, step)]


def test_free_margin_keeps_a_wall_seen_at_grazing_incidence():
    # a corridor 0.82 m wide seen from its centre line: far down it the beams graze the walls, and beams
    # overshooting by range noise clear the wall cells of the beams before them, unless the free ray
    # stops short of the surface (margin * (1 / sin(incidence) - 1) along the beam)
    wy = 0.41
    corridor = np.array([(-30.0, -wy, 30.0, -wy), (-30.0, wy, 30.0, wy)])

    def wall_cover(margin):
        maps = _map(_along(-2.0, 2.0, 0.5), corridor, margin=margin, sigma=0.02)
        g, o, r = full_dense(maps, 0)["logodds"], maps.geom[:2], maps.resolution
        iy = int(np.floor((wy - o[1]) / r))
        xs = np.arange(int((3.0 - o[0]) / r), int((12.0 - o[0]) / r))
        return float((g[iy - 1 : iy + 2, xs].max(axis=0) > 0).mean())

    without, with_margin = wall_cover(0.0), wall_cover(0.03)
    assert with_margin > 1.5 * without  # measured 0.44 against 0.24


def test_free_margin_does_not_move_a_surface_square_to_the_beams():
    # a wall square to the beams: free space reaches the wall cell, whatever the margin, so the wall is
    # not drawn towards the sensor (an earlier margin / sin(incidence) rule stopped a margin short)
    wall = np.array([(2.0, -3.0, 2.0, 3.0)])
    for margin in (0.0, 0.05, 0.2):
        g_maps = _map([np.zeros(3)] * 4, wall, margin=margin, max_range=5.0)
        g, o, r = full_dense(g_maps, 0)["logodds"], g_maps.geom[:2], g_maps.resolution
        iy = int(np.floor((0.0 - o[1]) / r))
        row = g[iy]
        cells_x = o[0] + (np.arange(row.size) + 0.5) * r
        assert np.all(row[(cells_x > 0.3) & (cells_x < 2.0)] < 0), margin  # free up to the wall cell
        assert row[np.argmin(np.abs(cells_x - 2.025))] > 0  # the wall cell is occupied


def _thick_corridor_map(seed=3):
    """A corridor whose walls are hit at two depths 3.5 cm apart, in neighbouring cells (wire mesh: some
    beams stop at the face, others on the wire behind it), mapped from poses along its centre line."""
    rng = np.random.default_rng(seed)
    maps = MapSet(1, MAP.resolution)
    xs = np.arange(-6.0, 6.0, 0.01)
    for px in np.arange(-2.0, 2.01, 0.5):
        pose = np.array([px, 0.0, 0.0])
        depth = rng.integers(0, 2, (2, xs.size)) * 0.035
        world = np.vstack([np.column_stack((xs, -0.48 - depth[0])), np.column_stack((xs, 0.48 + depth[1]))])
        pts = np.ascontiguousarray(world - pose[:2])  # heading 0: base frame = world shifted
        hit = np.ones(len(pts), bool)
        maps.prepare(pose[None, :], SENSOR, pts)
        maps.insert(0, pose, SENSOR, pts, hit, *LOGODDS)
    return maps


def test_fitted_lines_run_along_a_surface_two_cells_thick():
    # the two nearest means of a point on such a wall often lie one behind the other, across it; their
    # line then claims the wall constrains motion along the corridor. Lines fitted to five means do not
    from coopslam.kernels.correspond import correspondences

    maps = _thick_corridor_map()
    q = np.ascontiguousarray(np.column_stack((np.arange(-3.0, 3.0, 0.013), np.full(462, -0.48))))

    def across_fraction(k):
        count, a, b = correspondences(maps.tables[0], maps.data, maps.geom, q, 2, 0.0, k)
        u = (b - a)[count >= 2]
        u /= np.hypot(u[:, 0], u[:, 1])[:, None]
        return float((np.abs(u[:, 1]) > 0.5).mean()), int((count >= 2).sum())

    two, n_two = across_fraction(2)
    fitted, n_fit = across_fraction(5)
    assert n_two > 400 and n_fit > 400
    assert two > 0.15  # measured 0.37
    assert fitted < 0.01  # measured 0.0


def test_plicp_with_fitted_lines_finds_the_aisle_position_from_dividers():
    # the thick faces say nothing about the position along the corridor; dividers behind them (every
    # 1.2 m, as in the hen house) do, and fitted lines keep that: an 8 cm offset either way is undone
    rng = np.random.default_rng(4)

    def scene(x0, x1):
        xs = np.arange(x0, x1, 0.01)
        depth = rng.integers(0, 2, (2, xs.size)) * 0.035
        parts = [np.column_stack((xs, -0.48 - depth[0])), np.column_stack((xs, 0.48 + depth[1]))]
        yy = np.arange(0.53, 1.2, 0.01)
        for xd in np.arange(-6.0, 6.01, 1.2):
            if x0 <= xd <= x1:
                parts += [np.column_stack((np.full(yy.size, xd), -yy)), np.column_stack((np.full(yy.size, xd + 0.6), yy))]
        return np.vstack(parts)

    maps = MapSet(1, MAP.resolution)
    for px in np.arange(-2.0, 2.01, 0.5):
        pose = np.array([px, 0.0, 0.0])
        pts = np.ascontiguousarray(scene(-6.0, 6.0) - pose[:2])
        maps.prepare(pose[None, :], SENSOR, pts)
        maps.insert(0, pose, SENSOR, pts, np.ones(len(pts), bool), *LOGODDS)
    truth = np.array([0.25, 0.0, 0.0])
    pts = np.ascontiguousarray(scene(-4.0, 4.0) - truth[:2])
    prm = ScanMatcher(MatcherConfig(kind="plicp", trim_fraction=0.0, line_points=5, prior_weight_xy=3.0,
                                    prior_weight_theta=1.0), MAP).params
    for off in (0.08, -0.08):
        got, *_ = plicp_match(maps.tables[0], maps.data, maps.geom, truth + [off, 0.02, 0.01], pts, prm)
        np.testing.assert_allclose(got, truth, atol=0.002)


def test_line_extension_leaves_out_points_past_the_end_of_a_mapped_surface():
    # an L of walls mapped from inside, the upper wall only up to x = 0. Points on its line just past
    # that end (PL-ICP's final search radius reaches about a cell past the last cell mean) are matched to
    # the line carried on past the end with no limit, and left out with line_extension 0.5 (the line
    # there is a guess: the surface may turn, or end)
    mapped = np.array([(-2.0, 1.0, 0.0, 1.0), (-2.0, -1.0, -2.0, 1.0)])
    maps = _map([np.array([-1.0, 0.0, 0.0]), np.array([-0.8, 0.1, 0.0])], mapped, max_range=5.0)
    on_walls = [(x, 1.0) for x in np.linspace(-1.8, -0.2, 30)] + [(-2.0, y) for y in np.linspace(-0.8, 0.8, 30)]
    past_end = [(0.01, 1.0), (0.03, 1.0)]
    pose = np.zeros(3)

    def used(extension, extra):
        pts = np.ascontiguousarray(np.array(on_walls + extra))
        cfg = MatcherConfig(kind="plicp", trim_fraction=0.0, prior_weight_xy=0.0, prior_weight_theta=0.0,
                            line_extension=extension, min_correspondences=10)
        got, _, _, n_used, _ = plicp_match(maps.tables[0], maps.data, maps.geom, pose, pts,
                                           ScanMatcher(cfg, MAP).params)
        np.testing.assert_allclose(got, pose, atol=1e-3)
        return n_used

    assert used(1000.0, []) == used(0.5, []) == len(on_walls)
    assert used(1000.0, past_end) == len(on_walls) + 2
    assert used(0.5, past_end) == len(on_walls)
