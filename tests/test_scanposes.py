"""Every scan's pose from the processed scans' poses."""

from __future__ import annotations

import numpy as np

from coopslam.scanposes import ScanPoses, spread_gaps


def test_spread_gaps_distributes_the_gap_by_distance():
    # processed scans 0 and 4; scans 1-3 carried forward from 0 by 1 m steps along x; the chain reaches
    # x = 4 at scan 4 but the filter put scan 4 at (4.4, 0.2, 0.1): each scan gets its share of the gap
    owner = np.array([0, 0, 0, 0, 4, 4])
    rels = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [0, 0, 0], [0.5, 0, 0]], dtype=float)
    pose_of = {0: np.zeros(3), 4: np.array([4.4, 0.2, 0.1])}
    span_end = {4: np.array([4.0, 0.0, 0.0])}
    poses = np.vstack((rels[:4], pose_of[4], pose_of[4] + [0.5, 0, 0]))
    before = poses.copy()
    spread_gaps(poses, owner, rels, pose_of, span_end)
    gap = np.array([0.4, 0.2, 0.1])
    for k in (1, 2, 3):
        np.testing.assert_allclose(poses[k], before[k] + (k / 4) * gap, atol=1e-12)
    np.testing.assert_array_equal(poses[[0, 4, 5]], before[[0, 4, 5]])  # processed and last-span scans kept


def test_scans_before_the_first_processed_one_are_carried_back_by_odometry():
    sp = ScanPoses()
    sp.first_odoms += [np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0])]
    sp.add(0.0, -1, np.zeros(3))
    sp.add(0.1, -1, np.zeros(3))
    sp.add(0.2, 2, np.zeros(3))
    sp.add(0.3, 2, np.array([0.5, 0.0, 0.0]))
    poses = sp.poses({2: np.array([10.0, 0.0, np.pi / 2])}, first=2, spread=False)
    np.testing.assert_allclose(poses, [[10.0, -2.0, np.pi / 2], [10.0, -1.0, np.pi / 2], [10.0, 0.0, np.pi / 2],
                                       [10.0, 0.5, np.pi / 2]], atol=1e-12)
