"""The numba kernels against their plain-NumPy twins (coopslam.kernels.reference), on the synthetic room."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import MatcherConfig
from coopslam.kernels.correspond import correspondences
from coopslam.kernels.hillclimb import hillclimb_match
from coopslam.kernels.icp import icp_match
from coopslam.kernels.params import Param
from coopslam.kernels.plicp import plicp_information, plicp_match
from coopslam.kernels.reference import (
    correspondences_dense,
    count_scan_dense,
    hillclimb_match_dense,
    icp_match_dense,
    insert_scan_dense,
    plicp_information_dense,
    plicp_match_dense,
    score_scan_dense,
)
from coopslam.kernels.scoring import score_scan
from coopslam.mapping.grid import MapSet
from coopslam.matching.base import ScanMatcher
from coopslam.se2 import compose, transform_points
from tests.synthetic import CHANNEL_NAMES, LOGODDS, MAP, SENSOR, empty_dense, free_poses, full_dense, scan_at



def _random_scans(rng, n_scans):
    poses = free_poses(rng, n_scans)
    # 4 m usable range: beams through the door and down the long axis are clipped (free space only)
    scans = [scan_at(p, n_beams=int(rng.integers(90, 361)), usable_range=float(rng.uniform(2.0, 4.0)),
                     sigma=0.005, rng=rng) for p in poses]
    return poses, scans


def _assert_maps_equal(maps: MapSet, k: int, twin: dict):
    """MapSet.dense(k) equals the twin over the written tiles, and the twin is empty elsewhere."""
    res, t = maps.resolution, maps.tile_size
    for ch, key in enumerate(CHANNEL_NAMES):
        dense, origin = maps.dense(k, ch)
        c0 = round((origin[0] - maps.geom[0]) / res)
        r0 = round((origin[1] - maps.geom[1]) / res)
        assert c0 % t == 0 and r0 % t == 0
        h, w = dense.shape
        np.testing.assert_allclose(dense, twin[key][r0 : r0 + h, c0 : c0 + w], rtol=0, atol=1e-5, err_msg=key)
        outside = twin[key].copy()
        outside[r0 : r0 + h, c0 : c0 + w] = 0.0
        assert not outside.any(), f"{key}: the twin wrote outside MapSet.dense's crop"


@pytest.mark.parametrize("tile_size,margin,free_space", [(8, 0.0, True), (16, 0.0, True), (16, 0.03, True),
                                                         (16, 0.0, False)])
def test_insert_scan_matches_dense_twin(tile_size, margin, free_space):
    rng = np.random.default_rng(7 + tile_size)
    poses, scans = _random_scans(rng, 6)
    assert sum(int((~hit).sum()) for _, hit in scans) > 50  # clipped non-hit beams are exercised
    maps = MapSet(2, MAP.resolution, tile_size)
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(p[None, :], SENSOR, pts)
    assert maps.geom[0] < -3.0 and maps.geom[1] < -2.0  # negative world coordinates, cells >= 0
    twin = empty_dense(maps)
    origin = maps.geom[:2].copy()
    for p, (pts, hit) in zip(poses, scans):
        n = maps.insert(0, p, SENSOR, pts, hit, *LOGODDS, margin=margin, free_space=free_space)
        before = twin["logodds"].copy(), twin["hits"].copy()
        insert_scan_dense(twin, origin, MAP.resolution, p, SENSOR, pts, hit, *LOGODDS, margin=margin,
                          free_space=free_space)
        changed = (twin["logodds"] != before[0]) | (twin["hits"] != before[1])
        assert n >= changed.sum() > 0  # cells written (clamped ones count as written too)
    np.testing.assert_array_equal(maps.geom[:2], origin)  # prepared up front: the table never moved
    assert np.unique(maps.tables[0][maps.tables[0] >= 0]).size > 4  # the scans span many tiles
    _assert_maps_equal(maps, 0, twin)
    assert twin["logodds"].max() > LOGODDS[0]  # repeated updates
    # with free space the floor is reached; without, no cell is ever lowered (hits only, GMapping's particle maps)
    assert twin["logodds"].min() == (LOGODDS[2] if free_space else 0.0)

    # a copy-on-write sibling: map 1 shares map 0's tiles, then takes two more scans of its own
    maps.resample(np.array([0, 0]))
    sib = {key: v.copy() for key, v in twin.items()}
    for p, (pts, hit) in zip(poses[:2], scans[:2]):
        maps.insert(1, compose(p, [0.03, -0.02, 0.01]), SENSOR, pts, hit, *LOGODDS, margin=margin,
                    free_space=free_space)
        insert_scan_dense(sib, origin, MAP.resolution, compose(p, [0.03, -0.02, 0.01]), SENSOR, pts, hit, *LOGODDS,
                          margin=margin, free_space=free_space)
    _assert_maps_equal(maps, 0, twin)
    _assert_maps_equal(maps, 1, sib)


def test_count_scan_matches_dense_twin():
    """GMapping's hit/visit counting (the written map of the gmapping preset) against its twin."""
    rng = np.random.default_rng(5)
    poses, scans = _random_scans(rng, 5)
    maps = MapSet(1, MAP.resolution, 8)
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(p[None, :], SENSOR, pts)
    origin = maps.geom[:2].copy()
    shape = (maps.tables.shape[1] * maps.tile_size, maps.tables.shape[2] * maps.tile_size)
    twin = {key: np.zeros(shape) for key in ("visits", "mean_dx", "mean_dy", "hits")}
    for p, (pts, hit) in zip(poses, scans):
        before = twin["visits"].sum()
        n = maps.count(0, p, SENSOR, pts, hit)
        count_scan_dense(twin, origin, MAP.resolution, p, SENSOR, pts, hit)
        assert n == twin["visits"].sum() - before  # one update per visit
    got = full_dense(maps, 0)
    for key, twin_key in (("logodds", "visits"), ("mean_dx", "mean_dx"), ("mean_dy", "mean_dy"), ("hits", "hits")):
        np.testing.assert_allclose(got[key], twin[twin_key], rtol=0, atol=1e-5, err_msg=twin_key)
    # no update marker: the laser's own cell is visited by every beam of its scan
    assert twin["visits"].max() >= max(len(pts) for pts, _ in scans)
    assert (twin["hits"] <= twin["visits"]).all() and twin["hits"].max() > 1


@pytest.fixture(scope="module")
def random_map():
    rng = np.random.default_rng(11)
    poses, scans = _random_scans(rng, 5)
    maps = MapSet(1, MAP.resolution, MAP.tile_size)
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(p[None, :], SENSOR, pts)
    for p, (pts, hit) in zip(poses, scans):
        maps.insert(0, p, SENSOR, pts, hit, *LOGODDS)
    return maps


@pytest.mark.parametrize("kernel,step,free_check", [(0, 1, True), (1, 1, True), (2, 3, True), (1, 1, False)])
def test_score_scan_matches_dense_twin(random_map, kernel, step, free_check):
    maps = random_map
    grid = full_dense(maps, 0)
    rng = np.random.default_rng(kernel * 10 + step)
    for pose in free_poses(rng, 4):
        pts, _ = scan_at(pose, n_beams=180, max_range=4.0)
        for dp in ([0.0, 0.0, 0.0], [0.04, -0.03, 0.02], [-0.1, 0.07, -0.05]):
            p = compose(pose, dp)
            args = (SENSOR, pts, kernel, 0.0, 0.05, 0.075, -0.5, step, free_check)
            got = score_scan(maps.tables[0], maps.data, maps.geom, p, *args)
            want = score_scan_dense(grid, maps.geom[:2], maps.resolution, p, *args)
            assert got[2] == want[2]
            np.testing.assert_allclose(got[:2], want[:2], rtol=1e-9, atol=1e-9)
    assert got[2] > 0  # the poses see mapped walls


@pytest.mark.parametrize("radius,k", [(1, 2), (2, 2), (4, 2), (2, 3), (2, 5), (4, 8)])
def test_correspondences_match_dense_twin(random_map, radius, k):
    maps = random_map
    grid = full_dense(maps, 0)
    rng = np.random.default_rng(radius)
    # points near walls (matches), in free space (none) and outside the table (no tiles)
    pose = free_poses(rng, 1)[0]
    near = transform_points(pose, scan_at(pose, n_beams=120, max_range=4.0)[0])
    near = near + rng.normal(0.0, 0.05, near.shape)
    far = rng.uniform((-12.0, -12.0), (12.0, 12.0), (200, 2))
    pts = np.ascontiguousarray(np.vstack((near, far)))
    count, a, b = correspondences(maps.tables[0], maps.data, maps.geom, pts, radius, 0.0, k)
    count_t, a_t, b_t = correspondences_dense(grid, maps.geom[:2], maps.resolution, pts, radius, 0.0, k)
    np.testing.assert_array_equal(count, count_t)
    np.testing.assert_allclose(a, a_t, rtol=0, atol=1e-9)  # NaN where missing, in both
    np.testing.assert_allclose(b, b_t, rtol=0, atol=1e-9)
    assert (count == min(k, (2 * radius + 1) ** 2)).sum() > 50 and (count == 0).sum() > 50


@pytest.mark.parametrize("radius,k,window", [(2, 5, 1), (2, 5, 2), (4, 8, 3)])
def test_window_lines_match_dense_twin(random_map, radius, k, window):
    maps = random_map
    grid = full_dense(maps, 0)
    rng = np.random.default_rng(10 + window)
    pose = free_poses(rng, 1)[0]
    near = transform_points(pose, scan_at(pose, n_beams=120, max_range=4.0)[0])
    near = near + rng.normal(0.0, 0.05, near.shape)
    far = rng.uniform((-12.0, -12.0), (12.0, 12.0), (200, 2))
    pts = np.ascontiguousarray(np.vstack((near, far)))
    count, a, b = correspondences(maps.tables[0], maps.data, maps.geom, pts, radius, 0.0, k, window)
    count_t, a_t, b_t = correspondences_dense(grid, maps.geom[:2], maps.resolution, pts, radius, 0.0, k,
                                              window=window)
    np.testing.assert_array_equal(count, count_t)
    np.testing.assert_allclose(a, a_t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b, b_t, rtol=0, atol=1e-9)
    assert (count > k).sum() > 20 and (count == 0).sum() > 50  # window fits of more than k cells, and misses


def _plicp_twin(maps, grid, pose0, pts, prm):
    """plicp_match_dense with the kernel's parameter vector unpacked."""
    return plicp_match_dense(
        grid, maps.geom[:2], maps.resolution, pose0, pts, prm[Param.occ], int(prm[Param.max_iterations]),
        int(prm[Param.search_radius_cells]), int(prm[Param.final_radius_cells]), prm[Param.max_distance],
        prm[Param.trim_fraction], prm[Param.epsilon_xy], prm[Param.epsilon_theta], prm[Param.min_correspondences],
        prm[Param.prior_xy], prm[Param.prior_theta], prm[Param.line_extension], int(prm[Param.line_points]),
        int(prm[Param.line_window]))


def _plicp_against_twin(maps, grid, pose0, pts, prm):
    """The kernel's PL-ICP from pose0, held to its twin's (iterations, convergence, pairs and pose);
    returns (pose, iterations)."""
    got, it, conv, n_used, _ = plicp_match(maps.tables[0], maps.data, maps.geom, pose0, pts, prm)
    want, it_t, conv_t, n_t = _plicp_twin(maps, grid, pose0, pts, prm)
    assert (it, conv, n_used) == (it_t, conv_t, n_t)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    return got, it


def _cycling_params(limit):
    """The preset's trimming and prior, which can make PL-ICP's iterations cycle, at ``limit`` iterations."""
    cfg = MatcherConfig(kind="plicp", trim_fraction=0.1, prior_weight_xy=3.0, prior_weight_theta=1.0,
                        line_extension=1.0, max_iterations=limit)
    return ScanMatcher(cfg, MAP).params


def _started_off(rng, n):
    """(pose0, endpoints) of n scans at free poses of the random map, each started a few cm and degrees off."""
    for pose in free_poses(rng, n):
        pts, _ = scan_at(pose, n_beams=180, max_range=4.0, sigma=0.02, rng=rng)
        yield compose(pose, rng.normal(0.0, [0.05, 0.05, 0.03])), pts


@pytest.mark.parametrize("trim,prior,extension,points,window", [
    (0.1, 1.0, 1000.0, 2, 0), (0.0, 0.0, 1000.0, 2, 0), (0.3, 50.0, 1000.0, 2, 0), (0.0, 1.0, 1.0, 2, 0),
    (0.1, 1.0, 1000.0, 5, 0), (0.0, 1.0, 1.0, 4, 0), (0.1, 1.0, 1000.0, 5, 2), (0.0, 1.0, 1.0, 5, 1)])
def test_plicp_match_matches_dense_twin(random_map, trim, prior, extension, points, window):
    maps = random_map
    grid = full_dense(maps, 0)
    cfg = MatcherConfig(kind="plicp", trim_fraction=trim, prior_weight_xy=prior, prior_weight_theta=prior,
                        line_extension=extension, line_points=points, line_window=window)
    prm = ScanMatcher(cfg, MAP).params
    rng = np.random.default_rng(int(trim * 10 + prior))
    cases = 0
    for pose in free_poses(rng, 3):
        pts, _ = scan_at(pose, n_beams=180, max_range=4.0, sigma=0.01, rng=rng)
        for dp in ([0.1, -0.05, 0.03], [-0.12, 0.08, -0.05], [0.0, 0.15, 0.0]):
            _, it = _plicp_against_twin(maps, grid, compose(pose, dp), pts, prm)
            cases += it > 2
    assert cases >= 6  # real multi-iteration runs, not early exits


def test_plicp_flipping_between_two_poses_ends_where_its_last_iteration_would(random_map):
    # trimming can flip the kept pairs back and forth, so that the iterations alternate between two poses
    # and never converge; the kernel stops at the first repeat, and must still return what the last
    # iteration returns: the twin, which runs every iteration, ends on one pose for an even limit and on
    # the other for an odd one
    maps = random_map
    grid = full_dense(maps, 0)
    prms = [_cycling_params(limit) for limit in (29, 30)]
    flipping = 0
    for pose0, pts in _started_off(np.random.default_rng(3), 40):
        ends = [_plicp_against_twin(maps, grid, pose0, pts, prm)[0] for prm in prms]
        flipping += np.abs(ends[0] - ends[1]).max() > 1e-6
    assert flipping >= 3


def test_plicp_cycling_through_three_or_four_poses_ends_where_its_last_iteration_would(random_map):
    # the kept pairs can cycle with a longer period too. The kernel, which stops at the first repeat,
    # picks out the scans whose ends differ over four successive limits (the twin is too slow to run on
    # all); on each of those it must return, at every limit, what the twin's last iteration returns
    maps = random_map
    grid = full_dense(maps, 0)
    prms = [_cycling_params(limit) for limit in (28, 29, 30, 31)]
    cycling = []
    for pose0, pts in _started_off(np.random.default_rng(5), 200):
        ends = [plicp_match(maps.tables[0], maps.data, maps.geom, pose0, pts, prm)[0] for prm in prms]
        if len({tuple(e) for e in ends}) >= 3:
            cycling.append((pose0, pts))
    assert len(cycling) >= 2  # period 3 or 4: three or four ends over four limits
    for pose0, pts in cycling:
        for prm in prms:
            _plicp_against_twin(maps, grid, pose0, pts, prm)


def test_plicp_parity_in_a_featureless_corridor():
    # two parallel walls, ends out of range: nothing constrains x; with no prior the system is near-singular
    corridor = np.array([(-8.0, -1.0, 8.0, -1.0), (-8.0, 1.0, 8.0, 1.0)])
    poses = np.array([[-0.5, 0.1, 0.0], [0.5, -0.2, 0.05]])
    scans = [scan_at(p, n_beams=360, max_range=3.0, usable_range=3.0, segments=corridor) for p in poses]
    maps = MapSet(1, MAP.resolution, MAP.tile_size)
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(p[None, :], SENSOR, pts)
    for p, (pts, hit) in zip(poses, scans):
        maps.insert(0, p, SENSOR, pts, hit, *LOGODDS)
    grid = full_dense(maps, 0)
    prm = ScanMatcher(MatcherConfig(kind="plicp", prior_weight_xy=0.0, prior_weight_theta=0.0), MAP).params
    truth = np.array([0.1, 0.0, 0.02])
    pts = np.ascontiguousarray(scan_at(truth, n_beams=360, max_range=3.0, segments=corridor)[0])
    for dp in ([0.1, -0.05, 0.03], [0.0, 0.1, 0.0]):
        pose0 = compose(truth, dp)
        got, _ = _plicp_against_twin(maps, grid, pose0, pts, prm)
        assert np.all(np.isfinite(got))
        assert abs(got[1] - truth[1]) < 0.005 and abs(got[2] - truth[2]) < 0.002  # y and heading found
        assert abs(got[0] - pose0[0]) < 0.01  # x is not observable: it stays where it started


def _information_twin(maps, grid, pose, pts, prm):
    return plicp_information_dense(
        grid, maps.geom[:2], maps.resolution, pose, pts, prm[Param.occ], int(prm[Param.final_radius_cells]),
        prm[Param.max_distance], prm[Param.trim_fraction], prm[Param.min_correspondences], prm[Param.prior_xy],
        prm[Param.prior_theta], prm[Param.line_extension], int(prm[Param.line_points]), int(prm[Param.line_window]))


@pytest.mark.parametrize("trim,prior,extension,points,window", [
    (0.1, 3.0, 1.0, 5, 2), (0.0, 0.0, 1000.0, 2, 0), (0.3, 1.0, 1000.0, 5, 0)])
def test_plicp_information_matches_dense_twin(random_map, trim, prior, extension, points, window):
    maps = random_map
    grid = full_dense(maps, 0)
    cfg = MatcherConfig(kind="plicp", trim_fraction=trim, prior_weight_xy=prior, prior_weight_theta=prior,
                        line_extension=extension, line_points=points, line_window=window)
    prm = ScanMatcher(cfg, MAP).params
    rng = np.random.default_rng(3)
    for pose in free_poses(rng, 3):
        pts, _ = scan_at(pose, n_beams=180, max_range=4.0, sigma=0.01, rng=rng)
        for dp in ([0.0, 0.0, 0.0], [0.03, -0.02, 0.01]):
            p = compose(pose, dp)
            got = plicp_information(maps.tables[0], maps.data, maps.geom, p, pts, prm)
            want = _information_twin(maps, grid, p, pts, prm)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
            assert got[0, 0] > 10 * max(prior, 1.0) and got[1, 1] > 10 * max(prior, 1.0)  # a room holds x and y


def test_plicp_information_in_a_corridor_is_the_prior_along_it():
    # two parallel walls along x, their ends out of range: the scan says nothing about x
    corridor = np.array([(-8.0, -1.0, 8.0, -1.0), (-8.0, 1.0, 8.0, 1.0)])
    maps = MapSet(1, MAP.resolution, MAP.tile_size)
    poses = np.array([[-0.5, 0.1, 0.0], [0.5, -0.2, 0.05]])
    scans = [scan_at(p, n_beams=360, max_range=3.0, usable_range=3.0, segments=corridor) for p in poses]
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(p[None, :], SENSOR, pts)
    for p, (pts, hit) in zip(poses, scans):
        maps.insert(0, p, SENSOR, pts, hit, *LOGODDS)
    prm = ScanMatcher(MatcherConfig(kind="plicp", prior_weight_xy=3.0, prior_weight_theta=1.0, line_points=5,
                                    line_window=2), MAP).params
    truth = np.array([0.1, 0.0, 0.0])
    # noisy ranges: with exact ones many residuals tie at the trim threshold, and rounding picks among them
    pts = np.ascontiguousarray(scan_at(truth, n_beams=360, max_range=3.0, segments=corridor, sigma=0.005,
                                       rng=np.random.default_rng(5))[0])
    h = plicp_information(maps.tables[0], maps.data, maps.geom, truth, pts, prm)
    np.testing.assert_allclose(h, _information_twin(maps, full_dense(maps, 0), truth, pts, prm), rtol=1e-12,
                               atol=1e-9)
    assert h[0, 0] == pytest.approx(3.0, abs=0.5)  # along the walls: the prior, and little else
    assert h[1, 1] > 100.0  # across them: every point
    cov = np.linalg.inv(h)
    assert np.sqrt(cov[0, 0]) > 5 * np.sqrt(cov[1, 1])  # the spread a draw keeps lies along the corridor


@pytest.mark.parametrize("trim", [0.0, 0.1, 0.3])
def test_icp_match_matches_dense_twin(random_map, trim):
    maps = random_map
    grid = full_dense(maps, 0)
    prm = ScanMatcher(MatcherConfig(kind="icp", trim_fraction=trim), MAP).params
    rng = np.random.default_rng(20 + int(trim * 10))
    cases = 0
    for pose in free_poses(rng, 3):
        pts, _ = scan_at(pose, n_beams=180, max_range=4.0, sigma=0.01, rng=rng)
        for dp in ([0.1, -0.05, 0.03], [-0.12, 0.08, -0.05]):
            pose0 = compose(pose, dp)
            got, it, conv, n_used, _ = icp_match(maps.tables[0], maps.data, maps.geom, pose0, pts, prm)
            want, it_t, conv_t, n_t = icp_match_dense(
                grid, maps.geom[:2], maps.resolution, pose0, pts, prm[Param.occ], int(prm[Param.max_iterations]),
                int(prm[Param.search_radius_cells]), int(prm[Param.final_radius_cells]), prm[Param.max_distance],
                prm[Param.trim_fraction], prm[Param.epsilon_xy], prm[Param.epsilon_theta],
                prm[Param.min_correspondences])
            assert (it, conv, n_used) == (it_t, conv_t, n_t)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
            cases += it > 2
    assert cases >= 4  # real multi-iteration runs, not early exits


@pytest.mark.parametrize("kernel,refinements", [(1, 5), (0, 2)])
def test_hillclimb_match_matches_dense_twin(random_map, kernel, refinements):
    maps = random_map
    grid = full_dense(maps, 0)
    prm = ScanMatcher(MatcherConfig(kind="hillclimb", kernel_size=kernel, refinements=refinements), MAP).params
    rng = np.random.default_rng(30 + kernel)
    for pose in free_poses(rng, 3):
        pts, _ = scan_at(pose, n_beams=180, max_range=4.0, sigma=0.01, rng=rng)
        for dp in ([0.06, -0.04, 0.03], [-0.1, 0.05, -0.04]):
            pose0 = compose(pose, dp)
            got, evals, _, _, best = hillclimb_match(maps.tables[0], maps.data, maps.geom, pose0, SENSOR, pts, prm)
            want, evals_t, best_t = hillclimb_match_dense(
                grid, maps.geom[:2], maps.resolution, pose0, SENSOR, pts, int(prm[Param.kernel]), prm[Param.occ],
                prm[Param.score_sigma], prm[Param.likelihood_sigma], prm[Param.null_likelihood], int(prm[Param.step]),
                prm[Param.linear_step], prm[Param.angular_step], int(prm[Param.refinements]))
            # the twin tries all six moves every round, the kernel not the move back to where it came from:
            # fewer scores, the same moves taken, so the same sums, to the bit
            assert evals < evals_t and evals > 6 * (refinements + 1)
            np.testing.assert_array_equal(got, want)
            assert best == pytest.approx(best_t, rel=1e-12)
