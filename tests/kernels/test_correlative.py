"""The correlative window search (coopslam.kernels.correlative) against its NumPy twins, and that it
finds a scan's pose from a guess that PL-ICP's capture range would not reach."""

from __future__ import annotations

import numpy as np

from coopslam.kernels.correlative import correlative_scores, correlative_search, likelihood_grid
from coopslam.kernels.reference import correlative_scores_dense, likelihood_grid_dense
from coopslam.mapping.grid import MapSet
from coopslam.se2 import compose
from tests.synthetic import LOGODDS, MAP, SENSOR, scan_at


def test_likelihood_grid_matches_twin():
    rng = np.random.default_rng(3)
    occ = rng.random((23, 31)) < 0.05
    occ[0, 0] = occ[-1, -1] = True  # occupied cells on the border: the blur is clipped there
    for radius, sigma in ((0, 1.0), (2, 1.0), (4, 1.7)):
        np.testing.assert_allclose(likelihood_grid(occ, radius, sigma), likelihood_grid_dense(occ, radius, sigma),
                                   rtol=0, atol=1e-12)


def test_scores_match_twin():
    rng = np.random.default_rng(5)
    grid = rng.random((40, 50))
    origin = np.array([-1.3, 0.4])
    pts = rng.uniform(-1.0, 1.0, (37, 2))
    pts[0] = (-5.0, 0.0)  # an endpoint off the grid counts 0
    center = np.array([0.1, 1.5, 0.3])
    thetas = np.linspace(-0.2, 0.2, 5)
    got = correlative_scores(grid, origin, 0.05, pts, center, 3, thetas)
    want = correlative_scores_dense(grid, origin, 0.05, pts, center, 3, thetas)
    assert got.shape == (5, 7, 7)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.all(correlative_scores(grid, origin, 0.05, pts[:0], center, 3, thetas) == 0.0)


def _room_grid(pose):
    maps = MapSet(1, MAP.resolution, MAP.tile_size)
    pts, hit = scan_at(pose, n_beams=360, usable_range=6.0)
    maps.prepare(pose[None, :], SENSOR, pts)
    maps.insert(0, pose, SENSOR, pts, hit, *LOGODDS, 0.0)
    lo, origin = maps.dense(0, 0)
    sig = 0.1 / MAP.resolution
    return likelihood_grid(lo > 0.0, int(np.ceil(3 * sig)), sig), np.array(origin)


def test_search_finds_a_pose_far_from_the_guess():
    truth = np.array([-1.9, 0.8, 0.2])
    grid, origin = _room_grid(truth)
    pts, hit = scan_at(truth, n_beams=360, usable_range=6.0)
    guess = compose(truth, np.array([0.15, -0.1, -0.3]))  # 18 cm and 17 degrees off
    thetas = np.arange(-40, 41) * 0.01
    pose, best, at_guess = correlative_search(grid, origin, MAP.resolution, pts[hit], guess, 5, thetas, 0.0, 0.0)
    assert np.hypot(*(pose[:2] - truth[:2])) < 0.05 and abs(pose[2] - truth[2]) < 0.02, pose
    assert best > 0.8 > at_guess
    # a window too small to reach the truth does not find it
    pose2, _, _ = correlative_search(grid, origin, MAP.resolution, pts[hit], guess, 1, thetas[35:46], 0.0, 0.0)
    assert abs(pose2[2] - truth[2]) > 0.2


def test_penalty_pulls_towards_the_guess():
    grid = np.ones((30, 30))  # flat: every pose scores the same, the penalty decides
    pts = np.array([[0.2, 0.1], [0.3, -0.2], [0.0, 0.3]])
    center = np.array([0.75, 0.75, 0.0])
    thetas = np.array([-0.1, 0.0, 0.1])
    pose, _, _ = correlative_search(grid, np.zeros(2), 0.05, pts, center, 3, thetas, 1.0, 1.0)
    np.testing.assert_allclose(pose, center, atol=1e-12)
