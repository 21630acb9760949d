"""The rules that keep surfaces where they were seen: the free-space margin of insertion, the visibility
and direction checks of PL-ICP's correspondences, unknown space in the likelihood, no-return beams as free space."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import MatcherConfig
from coopslam.kernels.icp import P, plicp_match
from coopslam.kernels.reference import plicp_match_dense
from coopslam.kernels.scoring import score_scan
from coopslam.mapping.grid import MapSet
from coopslam.matching.base import ScanMatcher
from coopslam.types import Scan
from tests.synthetic import LOGODDS, MAP, SENSOR, full_dense, scan_at


def _map(poses, segments, margin=0.0, max_range=20.0, sigma=0.0, seed=5, directions=False):
    rng = np.random.default_rng(seed)
    scans = [scan_at(p, n_beams=720, max_range=max_range, sigma=sigma, rng=rng, segments=segments) for p in poses]
    maps = MapSet(1, MAP.resolution, directions=directions)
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


def _posts():
    """A corridor with small square posts (0.1 m) along both walls."""
    segs = [(-6.0, -1.0, 8.0, -1.0), (-6.0, 1.0, 8.0, 1.0)]
    for x in (0.5, 1.0, 1.5, 2.0):
        for y in (-0.6, 0.5):
            s = 0.1
            segs += [(x, y, x + s, y), (x + s, y, x + s, y + s), (x + s, y + s, x, y + s), (x, y + s, x, y)]
    return np.array(segs)


def test_visibility_probe_stops_the_far_side_of_posts_pulling_the_scan():
    # posts mapped from one side only; a scan from beyond them sees their far faces, 0.1 m behind the
    # mapped near faces: matched to those, they pull the scan back along the corridor
    world = _posts()
    maps = _map(_along(-3.0, 0.0, 0.25), world, max_range=6.0, sigma=0.005, seed=4)
    truth = np.array([2.6, 0.0, 0.0])
    pts, hit = scan_at(truth, n_beams=720, max_range=6.0, segments=world)
    pts = np.ascontiguousarray(pts[hit])

    def error(probe):
        cfg = MatcherConfig(kind="plicp", trim_fraction=0.0, prior_weight_xy=0.0, prior_weight_theta=0.0,
                            visibility_probe=probe)
        pose, _, _, n_used, _ = plicp_match(maps.tables[0], maps.data, maps.geom, truth, SENSOR, pts,
                                            ScanMatcher(cfg, MAP).params)
        return pose - truth, n_used

    (e0, n0), (e1, n1) = error(0.0), error(1.5)
    assert e0[0] < -0.03  # pulled back by several cm (measured -7.6 cm)
    assert np.all(np.abs(e1[:2]) < 0.005) and n1 < n0  # far-side points left out (measured 0.1 mm)


def test_direction_gate_stops_the_far_side_of_posts_pulling_the_scan():
    # the same posts: their cells remember that their hits came from the -x side, and a beam from +x
    # ending on their far faces is not paired with those lines; no free space is needed for it. With
    # the improved preset's fitted lines and trimming (without trimming, the lines across the posts'
    # corners, which nothing else here outweighs, still pull: nothing else holds x in this corridor)
    world = _posts()
    maps = _map(_along(-3.0, 0.0, 0.25), world, max_range=6.0, sigma=0.005, seed=4, directions=True)
    truth = np.array([2.6, 0.0, 0.0])
    pts, hit = scan_at(truth, n_beams=720, max_range=6.0, segments=world)
    pts = np.ascontiguousarray(pts[hit])

    def error(gate, distance=0.0):
        cfg = MatcherConfig(kind="plicp", trim_fraction=0.1, prior_weight_xy=0.0, prior_weight_theta=0.0,
                            line_points=5, direction_gate=gate, direction_gate_distance=distance)
        pose, _, _, n_used, _ = plicp_match(maps.tables[0], maps.data, maps.geom, truth, SENSOR, pts,
                                            ScanMatcher(cfg, MAP).params)
        return pose - truth, n_used

    (e0, n0), (e1, n1), (e2, n2) = error(None), error(0.3), error(0.3, 0.2)
    assert e0[0] < -0.015  # pulled back (measured -2.4 cm)
    # far-side points left out: the pull is less than half (measured +1.0 cm; the lines across the posts'
    # corners, whose normals lie near 45 degrees, are not all checked)
    assert abs(e1[0]) < 0.5 * abs(e0[0]) and abs(e1[1]) < 0.003 and n1 < n0
    assert n2 == n0 and np.allclose(e2, e0)  # within the distance (all of them here) the gate lets pairs be
    # the NumPy twin drops the same pairs, from a start off the truth
    prm = ScanMatcher(MatcherConfig(kind="plicp", trim_fraction=0.1, prior_weight_xy=1.0, prior_weight_theta=1.0,
                                    direction_gate=0.3, direction_gate_distance=0.01), MAP).params
    start = truth + np.array([0.06, -0.03, 0.02])
    got, it, conv, n_used, _ = plicp_match(maps.tables[0], maps.data, maps.geom, start, SENSOR, pts, prm)
    want, it_t, conv_t, n_t = plicp_match_dense(
        full_dense(maps, 0), maps.geom[:2], maps.resolution, start, pts, prm[P["occ"]], int(prm[P["max_iterations"]]),
        int(prm[P["search_radius_cells"]]), int(prm[P["final_radius_cells"]]), prm[P["max_distance"]],
        prm[P["trim_fraction"]], prm[P["epsilon_xy"]], prm[P["epsilon_theta"]], prm[P["min_correspondences"]],
        prm[P["prior_xy"]], prm[P["prior_theta"]], SENSOR, direction_gate=0.3, direction_gate_distance=0.01)
    assert (it, conv, n_used) == (it_t, conv_t, n_t) and it > 2
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # a map without the direction channels lets every pair be
    plain = _map(_along(-3.0, 0.0, 0.25), world, max_range=6.0, sigma=0.005, seed=4)
    cfg = MatcherConfig(kind="plicp", trim_fraction=0.1, prior_weight_xy=0.0, prior_weight_theta=0.0, line_points=5,
                        direction_gate=0.3)
    got = plicp_match(plain.tables[0], plain.data, plain.geom, truth, SENSOR, pts, ScanMatcher(cfg, MAP).params)[0]
    np.testing.assert_allclose(got - truth, e0, atol=1e-12)


def test_mean_direction_channels_point_back_to_the_laser():
    # a wall square to the beams at x = 2 seen from the origin: its cells' mean direction is about -x;
    # seen also from the other side (a thin wall), the mean shortens to nothing along x
    wall = np.array([(2.0, -0.5, 2.0, 0.5)])
    one = _map([np.zeros(3)] * 3, wall, max_range=5.0, directions=True)
    both = _map([np.zeros(3), np.array([4.0, 0.0, np.pi])] * 2, wall, max_range=5.0, directions=True)
    for maps, want in ((one, -1.0), (both, 0.0)):
        g = full_dense(maps, 0)
        cells = g["hits"] > 0
        mean_x = float(np.sum(g["hits"][cells] * g["dir_x"][cells]) / g["hits"][cells].sum())
        assert mean_x == pytest.approx(want, abs=0.1)
        np.testing.assert_array_less(np.hypot(g["dir_x"], g["dir_y"])[cells], 1.0 + 1e-6)


def test_skip_unknown_drops_the_null_term_for_endpoints_in_unmapped_space():
    wall = np.array([(2.0, -3.0, 2.0, 3.0)])
    maps = _map([np.zeros(3)] * 2, wall, max_range=5.0)
    # half the endpoints on the mapped wall, half far beyond the map
    pts = np.array([[2.01, y] for y in np.linspace(-1.0, 1.0, 10)] + [[9.0, y] for y in np.linspace(-1.0, 1.0, 10)])
    args = (maps.tables[0], maps.data, maps.geom, np.zeros(3), SENSOR, pts, 1, 0.0, 0.05, 0.075, -0.5, 1)
    sc0, ll0, n0 = score_scan(*args, False)
    sc1, ll1, n1 = score_scan(*args, True)
    assert (sc0, n0) == (sc1, n1) and n0 == 10
    assert np.isclose(ll1 - ll0, 10 * 0.5 / 0.075)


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
        got, *_ = plicp_match(maps.tables[0], maps.data, maps.geom, truth + [off, 0.02, 0.01], SENSOR, pts, prm)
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
        got, _, _, n_used, _ = plicp_match(maps.tables[0], maps.data, maps.geom, pose, SENSOR, pts,
                                           ScanMatcher(cfg, MAP).params)
        np.testing.assert_allclose(got, pose, atol=1e-3)
        return n_used

    assert used(1000.0, []) == used(0.5, []) == len(on_walls)
    assert used(1000.0, past_end) == len(on_walls) + 2
    assert used(0.5, past_end) == len(on_walls)
