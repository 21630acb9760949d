"""The coarse search's fixed point set (matcher.coarse_fixed_points): which endpoints it climbs on."""

from __future__ import annotations

import numpy as np

from coopslam.config import MatcherConfig
from coopslam.kernels.icp import _matched_at
from coopslam.matching.base import ScanMatcher
from tests.synthetic import MAP, SENSOR, build_maps, scan_at


def test_the_climb_keeps_the_endpoints_matched_at_the_prediction():
    pose = np.array([-0.2, 0.4, 0.3])
    pts, hit = scan_at(pose, n_beams=180, usable_range=6.0, sigma=0.005, rng=np.random.default_rng(1))
    maps = build_maps([pose], [(pts, hit)])
    prm = ScanMatcher(MatcherConfig(kind="plicp", coarse_fixed_points=True), MAP).params
    mapped = np.ascontiguousarray(pts[hit])
    # endpoints on ground the map never saw: 20 of them, 3-4 m beyond the room's east wall
    rng = np.random.default_rng(2)
    unseen = np.column_stack((rng.uniform(6.0, 7.0, 20), rng.uniform(-1.0, 1.0, 20)))
    both = np.ascontiguousarray(np.vstack((mapped, unseen)))
    kept = _matched_at(maps.tables[0], maps.data, maps.geom, pose, SENSOR, both, prm)
    assert kept.shape[0] >= 0.95 * mapped.shape[0]  # the mapped endpoints stay (bar a few noisy ones)
    assert not np.isin(kept[:, 0], unseen[:, 0]).any()  # the unseen ones go
    # a prediction so far off that fewer than half match: the climb gets every endpoint
    far = pose + np.array([0.6, -0.5, 0.4])
    np.testing.assert_array_equal(_matched_at(maps.tables[0], maps.data, maps.geom, far, SENSOR, both, prm), both)
