"""Scan beams to endpoints: hits, free-space-only beams, and the counts the report keeps."""

from __future__ import annotations

import numpy as np

from coopslam.scanpoints import scan_points
from coopslam.types import Scan


def test_no_return_beams_become_free_space_endpoints():
    ranges = np.array([1.0, 40.0, np.inf, 0.0, np.nan, 2.0])
    scan = Scan(stamp=0.0, ranges=ranges, angle_min=0.0, angle_increment=0.1, range_min=0.1, range_max=40.0,
                laser_offset=np.zeros(3), odom=np.zeros(3))
    sp = scan_points(scan)
    pts, hit, n_bad = sp.pts, sp.hit, sp.invalid
    assert pts.shape[0] == 2 and hit.all() and n_bad == 4
    sp = scan_points(scan, no_return_free=10.0)
    pts, hit, n_bad = sp.pts, sp.hit, sp.invalid
    assert pts.shape[0] == 4 and n_bad == 2  # the max-range and +inf beams join, zero and NaN stay out
    np.testing.assert_array_equal(hit, [True, False, False, True])
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), [1.0, 10.0, 10.0, 2.0])


def test_usable_range_clips_to_free_space():
    ranges = np.array([1.0, 5.0, 3.0])
    scan = Scan(stamp=0.0, ranges=ranges, angle_min=0.0, angle_increment=0.1, range_min=0.1, range_max=40.0,
                laser_offset=np.array([0.2, 0.0, 0.0]), odom=np.zeros(3))
    sp = scan_points(scan, usable_range=2.5)
    np.testing.assert_array_equal(sp.hit, [True, False, False])
    assert sp.clipped == 2 and sp.invalid == 0 and sp.hits == 1
    np.testing.assert_allclose(np.hypot(sp.pts[:, 0] - 0.2, sp.pts[:, 1]), [1.0, 2.5, 2.5])
    np.testing.assert_array_equal(sp.sensor, [0.2, 0.0])
