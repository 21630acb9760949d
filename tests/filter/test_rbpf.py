"""The RBPF on a short drive through the synthetic room with noisy odometry: accuracy, determinism, the
shared trajectory tree and the best path."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import preset
from coopslam.filter.rbpf import RBPF, sample_proposal
from coopslam.filter.tree import chain
from coopslam.se2 import compose, relative, wrap_angle
from tests.synthetic import SENSOR, scan_at

# true robot poses at the processed scans: a loop around the pillar's east side, 0.2-0.35 m apart
TRUTH = np.array([[-0.3, -1.3, 0.3], [0.0, -1.2, 0.6], [0.25, -0.95, 0.9], [0.4, -0.65, 1.2], [0.45, -0.3, 1.5],
                  [0.4, 0.05, 1.8], [0.2, 0.3, 2.2], [-0.1, 0.45, 2.6], [-0.4, 0.5, 3.0]])
INDICES = [0, 3, 4, 8, 11, 12, 17, 20, 26]  # input indices of the processed scans (the rest were skipped)
ODOM0 = np.array([4.0, -7.0, -1.0])  # the odometry frame is not the map frame


def drive(seed: int = 0):
    """Odometry poses and scans (pts, hit) along TRUTH. The odometry overestimates distance by 8 % and
    turns 0.03 rad too far per step, plus noise of 2 cm / 0.6 deg per step."""
    rng = np.random.default_rng(seed)
    odom = [ODOM0]
    for a, b in zip(TRUTH[:-1], TRUTH[1:]):
        inc = relative(a, b) * [1.08, 1.08, 1.0] + [0.0, 0.0, 0.03] + rng.normal(0.0, [0.02, 0.02, 0.01])
        odom.append(compose(odom[-1], inc))
    scans = [scan_at(t, n_beams=180, usable_range=4.0, sigma=0.01, rng=rng) for t in TRUTH]
    return np.array(odom), scans


def run_filter(name: str = "improved", seed: int = 1, particles: int = 12, steps: int = len(TRUTH), **changes):
    cfg = preset(name).updated({"filter": {"particles": particles}, **changes})
    pf = RBPF(cfg, np.random.default_rng(seed))
    odom, scans = drive()
    for i in range(steps):
        pts, hit = scans[i]
        pf.process(INDICES[i], odom[i], SENSOR, pts, hit, initial_pose=TRUTH[0])
    return pf


@pytest.fixture(scope="module")
def improved():
    return run_filter("improved")


@pytest.mark.parametrize("name", ["improved", "gmapping"])
def test_particles_end_near_truth(name, improved):
    pf = improved if name == "improved" else run_filter(name)
    odom, _ = drive()
    dead = compose(TRUTH[0], relative(odom[0], odom[-1]))  # odometry alone
    dead_err = np.hypot(*(dead[:2] - TRUTH[-1, :2]))
    dist = np.hypot(*(pf.poses[:, :2] - TRUTH[-1, :2]).T)
    dth = np.degrees(np.abs(wrap_angle(pf.poses[:, 2] - TRUTH[-1, 2])))
    w = pf.weights
    mean_err = np.hypot(*(w @ pf.poses[:, :2] - TRUTH[-1, :2]))
    best = pf.best
    msg = (f"{name}: best {dist[best] * 100:.1f} cm / {dth[best]:.2f} deg, weighted mean {mean_err * 100:.1f} cm, "
           f"{np.mean((dist < 0.05) & (dth < 2)):.0%} of particles within 5 cm / 2 deg, odometry alone "
           f"{dead_err * 100:.1f} cm")
    assert dead_err > 0.15, msg  # the odometry really drifted
    assert dist[best] < 0.05 and dth[best] < 1.0 and mean_err < 0.03, msg
    # a particle the motion noise threw out of the matcher's reach may remain, but it carries no weight
    assert np.mean((dist < 0.05) & (dth < 2)) >= 0.75, msg
    assert w[dist > 0.1].sum() < 1e-6, msg
    assert pf.stats.updates == len(TRUTH) and np.mean(pf.stats.match_used) == 1.0


def test_same_seed_same_poses_and_maps(improved):
    again = run_filter("improved")
    np.testing.assert_array_equal(again.poses, improved.poses)
    np.testing.assert_array_equal(again.logw, improved.logw)
    for k in range(improved.n):
        for ch in range(4):
            a, oa = again.maps.dense(k, ch)
            b, ob = improved.maps.dense(k, ch)
            assert oa == ob
            np.testing.assert_array_equal(a, b)
    other = run_filter("improved", seed=2)
    assert not np.array_equal(other.poses, improved.poses)


def test_trajectory_tree_shares_nodes():
    # resample at every step (Neff gate off), so siblings appear
    pf = run_filter("gmapping", steps=4, resampler={"neff_threshold": 1.0})
    assert pf.stats.resamplings == 3
    parents = [node.parent for node in pf.nodes]
    distinct = {id(p) for p in parents}
    assert len(distinct) == pf.stats.diversity[-1] < pf.n
    siblings = [(i, j) for i in range(pf.n) for j in range(i + 1, pf.n) if parents[i] is parents[j]]
    assert siblings
    i, j = siblings[0]
    assert pf.nodes[i] is not pf.nodes[j]  # each particle has its own newest node ...
    assert pf.nodes[i].parent is pf.nodes[j].parent  # ... over one shared history
    for node in pf.nodes:  # every chain has one node per processed scan, newest = the particle's pose
        idx, _ = chain(node)
        assert list(idx) == INDICES[:4]
    np.testing.assert_array_equal(np.array([n.pose for n in pf.nodes]), pf.poses)


def test_best_path_is_the_processed_indices_in_order(improved):
    idx, poses = improved.best_path()
    assert idx.dtype == np.int64 and list(idx) == INDICES
    assert poses.shape == (len(INDICES), 3)
    np.testing.assert_array_equal(poses[-1], improved.poses[improved.best])
    np.testing.assert_array_equal(poses[0], TRUTH[0])  # the given initial pose
    err = np.hypot(poses[:, 0] - TRUTH[:, 0], poses[:, 1] - TRUTH[:, 1])
    assert err.max() < 0.05, err


def test_voxel_subsample_keeps_the_first_point_of_each_voxel_in_scan_order():
    from coopslam.filter.rbpf import voxel_subsample

    pts = np.array([[0.01, 0.01], [0.31, 0.0], [0.02, 0.04], [-0.01, 0.0], [0.33, 0.01], [1.0, 1.0]])
    np.testing.assert_array_equal(voxel_subsample(pts, None), pts)
    np.testing.assert_array_equal(voxel_subsample(pts, 0.05), pts[[0, 1, 3, 5]])  # -0.01 is the next voxel
    assert voxel_subsample(np.empty((0, 2)), 0.05).shape == (0, 2)


def test_voxel_thins_dense_near_hits_and_keeps_sparse_far_ones():
    # a scan of the synthetic room: 1-degree beams are dense near the laser and sparse far from it
    pts, hit = scan_at(TRUTH[0], n_beams=360, usable_range=4.0)
    pf = RBPF(preset("improved").updated({"matcher": {"voxel": 0.05}}), np.random.default_rng(0))
    thin = pf.match_points(pts, hit)
    full = pts[hit]
    rng_full, rng_thin = np.hypot(*full.T), np.hypot(*thin.T)
    near, far = np.median(rng_full) * 0.7, np.median(rng_full) * 1.3
    assert (rng_thin < near).sum() < 0.8 * (rng_full < near).sum()
    assert (rng_thin > far).sum() > 0.9 * (rng_full > far).sum()
    cells = np.floor(thin / 0.05).astype(int)
    assert len(np.unique(cells, axis=0)) == len(thin)  # one per voxel


@pytest.mark.parametrize("cull, far", [(0.0, True), (1e-6, True), (1e-6, False)])
def test_a_lost_particle_is_culled_between_resamplings(cull, far):
    """A particle whose weight fell to nothing and that lies far from the best one is replaced by a copy
    of the best at the next update when the Neff test does not fire (filter.cull_weight); with culling
    off, or near the best, it lives on."""
    pf = run_filter("improved", steps=len(TRUTH) - 1, filter={"particles": 12, "cull_weight": cull})
    k0 = (pf.best + 1) % pf.n
    pf.logw[k0] = pf.logw.max() - 1e5  # no weight left
    if far:  # 2 m and 1 rad off: out of the matcher's reach
        pf.poses[k0] = compose(pf.poses[k0], [2.0, 0.0, 1.0])
    resamplings, culled = pf.stats.resamplings, pf.stats.culled
    odom, scans = drive()
    pf.process(INDICES[-1], odom[-1], SENSOR, *scans[-1])
    assert pf.stats.resamplings == resamplings  # the Neff test did not fire: 11 of 12 particles carry weight
    if cull == 0.0 or not far:
        assert pf.stats.culled == culled and pf.weights[k0] < 1e-9
        return
    assert pf.stats.culled == culled + 1
    assert pf.weights.min() > 1e-3
    siblings = [k for k in range(pf.n) if k != k0 and pf.nodes[k].parent is pf.nodes[k0].parent]
    assert siblings  # the culled particle now continues another particle's history
    np.testing.assert_array_equal(pf.nodes[k0].pose, pf.poses[k0])
    assert all(pf.nodes[k0] is not pf.nodes[k] for k in siblings)


def test_sample_proposal_draws_from_the_match_covariance():
    # information of a corridor along x: weak along it (3 = the prior), strong across it and in heading
    info = np.diag([3.0, 400.0, 900.0])
    n = 4000
    poses = np.tile([1.0, 2.0, 3.1], (n, 1))  # near +pi: drawn headings wrap
    ok = np.ones(n, bool)
    ok[:10] = False
    drawn, spread = sample_proposal(poses, np.broadcast_to(info, (n, 3, 3)), ok, 0.05, np.random.default_rng(0))
    np.testing.assert_array_equal(drawn[:10], poses[:10])  # a failed match stays where it is
    assert np.all(spread[:10] == 0.0)
    d = drawn[10:] - poses[10:]
    d[:, 2] = wrap_angle(d[:, 2])
    want = 0.05 / np.sqrt(np.diag(info))
    np.testing.assert_allclose(d.std(axis=0), want, rtol=0.05)
    assert abs(np.corrcoef(d[:, 0], d[:, 1])[0, 1]) < 0.05
    np.testing.assert_allclose(spread[10:], want[0])
    assert np.all(np.abs(drawn[:, 2]) <= np.pi)
    again, _ = sample_proposal(poses, np.broadcast_to(info, (n, 3, 3)), ok, 0.05, np.random.default_rng(0))
    np.testing.assert_array_equal(again, drawn)  # seeded


def test_proposal_sigma_spreads_the_particles_and_stays_seeded():
    off = run_filter("improved")
    on = run_filter("improved", filter={"particles": 12, "proposal_sigma": 0.02})
    assert len(on.stats.proposal_spread) == on.stats.updates - 1 and not off.stats.proposal_spread
    assert all(0.0 < s < 0.05 for s in on.stats.proposal_spread)  # a room holds the pose: a small spread
    assert not np.array_equal(on.poses, off.poses)
    dist = np.hypot(*(on.poses[on.best, :2] - TRUTH[-1, :2]))
    assert dist < 0.05
    again = run_filter("improved", filter={"particles": 12, "proposal_sigma": 0.02})
    np.testing.assert_array_equal(again.poses, on.poses)


def straight_run(odometry_scale: bool, prior: float = 3.0, scale: float = 1.05, steps: int = 16):
    """A straight drive along y = -1.5 through the room, 0.3 m per processed scan, the odometry reporting
    ``scale`` times the distance; returns the filter and the true last pose."""
    truth = np.array([[-2.5 + 0.3 * i, -1.5, 0.0] for i in range(steps)])
    cfg = preset("improved").updated({
        "filter": {"particles": 8, "linear_update": 0.2, "odometry_scale": odometry_scale,
                   "odometry_scale_min_distance": 1.0},
        "matcher": {"prior_weight_xy": prior}})
    pf = RBPF(cfg, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    odom = ODOM0.copy()
    for i, t in enumerate(truth):
        if i:
            odom = compose(odom, relative(truth[i - 1], t) * [scale, scale, 1.0])
        pts, hit = scan_at(t, n_beams=180, usable_range=4.0, sigma=0.01, rng=rng)
        pf.process(i, odom, SENSOR, pts, hit, initial_pose=truth[0])
    return pf, truth[-1]


def test_odometry_scale_learns_the_odometry_error_and_unbiases_the_prior():
    off, _ = straight_run(False)
    on, _ = straight_run(True)
    assert off.odometry_scale == 1.0  # off: never estimated
    assert on.odometry_scale == pytest.approx(1 / 1.05, abs=0.01)
    # a strong prior holds the match near the odometry's prediction, which runs 5 % long without the
    # estimate (the estimate itself then learns slowly: the matches it learns from lean on the prior)
    off, last = straight_run(False, prior=20.0)
    on, _ = straight_run(True, prior=20.0)
    err_off = abs(off.poses[off.best, 0] - last[0])
    err_on = abs(on.poses[on.best, 0] - last[0])
    assert err_off > 0.04 and err_on < 0.6 * err_off


def test_odometry_scale_waits_for_its_minimum_distance_and_is_clipped():
    pf, _ = straight_run(True, steps=3)  # 0.6 m travelled: below the 1 m minimum
    assert pf.odometry_scale == 1.0
    pf, _ = straight_run(True, scale=1.5)
    assert pf.odometry_scale == pytest.approx(1 - pf.config.filter.odometry_scale_max_error)
