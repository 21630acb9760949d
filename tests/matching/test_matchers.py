"""The three scan matchers on the synthetic room: each recovers known SE(2) offsets, PL-ICP converges in
fewer iterations than point-to-point ICP, the batch equals the single match, and the fallback."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import MapConfig, MatcherConfig
from coopslam.kernels.params import MatchParams, Param
from coopslam.mapping.grid import MapSet
from coopslam.matching.base import ScanMatcher, make_matcher
from coopslam.se2 import compose, relative
from tests.synthetic import LOGODDS, MAP, SENSOR, free_poses, scan_at

OFFSETS = np.array([[0.1, -0.05, 0.03], [-0.08, 0.1, -0.04], [0.05, 0.12, 0.05], [-0.12, -0.06, -0.02],
                    [0.0, 0.0, 0.06], [0.15, 0.0, 0.0]])  # in the robot frame: (m, m, rad)
TRUTHS = free_poses(np.random.default_rng(0), 6, clearance=0.5)  # none of them is a map pose


@pytest.fixture(scope="module")
def queries():
    """(truth, endpoints) pairs: 360-beam scans with 5 mm range noise, hits only."""
    rng = np.random.default_rng(1)
    out = []
    for t in TRUTHS:
        pts, hit = scan_at(t, n_beams=360, max_range=4.0, sigma=0.005, rng=rng)
        out.append((t, np.ascontiguousarray(pts[hit])))
    return out


def _run(kind, maps, queries, **changes):
    m = ScanMatcher(MatcherConfig(kind=kind, **changes), MAP)
    return [(t, o, m.match(maps.tables[0], maps.data, maps.geom, compose(t, o), SENSOR, pts))
            for t, pts in queries for o in OFFSETS]


# (max xy error m, max theta error deg); GMapping's hill climbing stops in local optima of its discrete score
# (the count of matched beams jumps), measured here up to 1.0 deg, so its bound is looser.
BOUNDS = {"hillclimb": (0.02, 1.2), "icp": (0.01, 0.5), "plicp": (0.01, 0.5)}


@pytest.mark.parametrize("kind", ["hillclimb", "icp", "plicp"])
def test_matcher_recovers_known_offsets(room_map, queries, kind):
    runs = _run(kind, room_map, queries)
    err = np.array([relative(t, r.pose) for t, _, r in runs])
    xy = np.hypot(err[:, 0], err[:, 1])
    th = np.degrees(np.abs(err[:, 2]))
    msg = (f"{kind}: xy max {xy.max() * 100:.2f} cm, theta max {th.max():.3f} deg, median {np.median(th):.3f} deg "
           f"over {len(runs)} cases")
    max_xy, max_th = BOUNDS[kind]
    assert xy.max() < max_xy and th.max() < max_th, msg
    assert np.median(xy) < 0.005 and np.mean(th < 0.5) >= 0.9, msg
    assert all(r.used_match for _, _, r in runs)
    if kind == "plicp":
        assert np.mean([r.converged for _, _, r in runs]) >= 0.9, msg


def test_plicp_needs_fewer_iterations_than_icp(room_map, queries):
    icp = np.array([r.iterations for *_, r in _run("icp", room_map, queries)])
    plicp = np.array([r.iterations for *_, r in _run("plicp", room_map, queries)])
    msg = (f"mean iterations icp {icp.mean():.1f} (min {icp.min()}, max {icp.max()}), plicp {plicp.mean():.1f} "
           f"(min {plicp.min()}, max {plicp.max()}); per case icp - plicp min {np.min(icp - plicp)}")
    print(msg)
    assert np.all(plicp < icp), msg
    assert plicp.mean() < 0.5 * icp.mean(), msg


def test_match_all_equals_match_one(room_map, queries):
    # three maps over one pool: 0 and 2 share tiles, 1 got an extra (shifted) scan of its own
    maps = MapSet(3, MAP.resolution, MAP.tile_size)
    extra = np.array([0.9, -1.4, 1.0])
    t, pts = queries[2]
    for p in (t, extra):
        maps.prepare(p[None, :], SENSOR, scan_at(p, n_beams=360, usable_range=4.0)[0])
    for k in range(3):
        maps.insert(k, t, SENSOR, *scan_at(t, n_beams=360, usable_range=4.0), *LOGODDS)
    maps.insert(1, compose(extra, [0.05, 0.0, 0.02]), SENSOR, *scan_at(extra, n_beams=360, usable_range=4.0), *LOGODDS)
    poses = np.array([compose(t, o) for o in OFFSETS[:3]])
    for kind in ("hillclimb", "icp", "plicp"):
        m = make_matcher(MatcherConfig(kind=kind), MAP)
        batch = m.match_all(maps.tables, maps.data, maps.geom, poses, SENSOR, pts)
        for k in range(3):
            one = m.match(maps.tables[k], maps.data, maps.geom, poses[k], SENSOR, pts)
            np.testing.assert_array_equal(batch.poses[k], one.pose)
            assert (batch.iterations[k], batch.converged[k], batch.used_match[k]) == (
                one.iterations, one.converged, one.used_match)
            assert batch.score[k] == one.score and batch.loglik[k] == one.loglik


@pytest.mark.parametrize("kind", ["hillclimb", "icp", "plicp"])
def test_nothing_to_match_keeps_the_initial_pose(kind):
    pose0 = np.array([0.3, -0.2, 0.5])
    pts, _ = scan_at(pose0, n_beams=180, max_range=4.0)
    empty = MapSet(1, MAP.resolution, MAP.tile_size)
    empty.prepare(pose0[None, :], SENSOR, pts)
    r = ScanMatcher(MatcherConfig(kind=kind), MAP).match(empty.tables[0], empty.data, empty.geom, pose0, SENSOR, pts)
    assert not r.used_match
    np.testing.assert_array_equal(r.pose, pose0)
    assert r.score == 0.0 and r.loglik == pytest.approx(len(pts) * -0.5 / 0.075)


def test_params_vector_packs_the_config():
    cfg = MatcherConfig(kind="icp", search_radius=0.3, final_radius=0.1, likelihood_skip=2, max_iterations=17,
                        trim_fraction=0.25, prior_weight_theta=3.0, kernel_size=2)
    m = ScanMatcher(cfg, MapConfig(resolution=0.05, occupied_logodds=0.4))
    assert m.code == 1 and m.params.shape == (len(MatchParams._fields),) and m.params.dtype == np.float64
    v = MatchParams(*m.params)
    assert v.search_radius_cells == 6 and v.final_radius_cells == 2
    assert v.step == 3 and v.max_iterations == 17 and v.kernel == 2
    assert v.trim_fraction == 0.25 and v.prior_theta == 3.0 and v.occ == 0.4
    assert m.params[Param.score_sigma] == cfg.score_sigma


def test_radius_in_cells_is_not_inflated_by_rounding():
    m = ScanMatcher(MatcherConfig(search_radius=0.14, final_radius=0.28), MapConfig(resolution=0.02))
    v = MatchParams(*m.params)
    assert (v.search_radius_cells, v.final_radius_cells) == (7, 14)
