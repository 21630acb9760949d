"""The RBPF on a short drive through the synthetic room with noisy odometry: accuracy, determinism, the
shared trajectory tree and the best path."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import preset
from coopslam.filter.rbpf import RBPF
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


def test_reanchor_goes_on_from_the_given_history():
    pf = run_filter("improved", steps=6)
    idx, before = pf.best_path()
    odom, scans = drive()
    # the history moved as a loop closure would: a turn and a shift growing along it
    grow = np.linspace(0.0, 1.0, len(before))[:, None] * [0.04, -0.03, 0.02]
    history = before + grow
    poses = pf.poses.copy()
    best = pf.best
    kept = [(SENSOR, scans[i][0].astype(np.float32), scans[i][1]) for i in range(6)]
    pf.reanchor(idx, history, kept)
    # every particle on one map, the one drawn at the history with the filter's own settings
    ref = RBPF(pf.config, np.random.default_rng(0))
    for i, pose in enumerate(history):
        ref.maps.prepare(pose[None], SENSOR, kept[i][1].astype(np.float64))
        mc = pf.config.map
        ref.maps.insert(0, pose, SENSOR, kept[i][1].astype(np.float64), kept[i][2], mc.l_occ, mc.l_free, mc.l_min,
                        mc.l_max, mc.free_margin, mc.filter_free_space)
    want, origin = ref.maps.dense(0)
    for k in range(pf.n):
        got, o = pf.maps.dense(k)
        assert o == origin
        np.testing.assert_array_equal(got, want)
    # the best particle is at the history's end, every other moved by the same correction
    np.testing.assert_allclose(pf.poses[best], history[-1], atol=1e-12)
    correction = compose(history[-1], relative(poses[best], np.zeros(3)))
    np.testing.assert_allclose(pf.poses, compose(correction, poses).reshape(-1, 3), atol=1e-9)
    np.testing.assert_array_equal(pf.anchor, pf.poses)
    for node in pf.nodes:  # one shared history, each particle's own newest node
        i2, p2 = chain(node)
        assert list(i2) == list(idx)
        np.testing.assert_array_equal(p2[:-1], history[:-1])
    # and it goes on from there: the next scan matches near the truth moved by the correction
    pf.process(INDICES[6], odom[6], SENSOR, *scans[6])
    want_pose = compose(correction, TRUTH[6])
    assert np.hypot(*(pf.poses[pf.best, :2] - want_pose[:2])) < 0.05
