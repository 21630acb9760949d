"""RosbagDataset on the benchmark bags of the shared data (tests/shared.py; skipped when absent)."""

import gzip
import itertools
import math

import numpy as np
import pytest

from coopslam.datasets.rosbag import RosbagDataset
from coopslam.errors import InputError
from tests.shared import DATA, needs_data

INTEL_BAG = DATA / "freiburg" / "intel.bag"
INTEL_CLF = DATA / "freiburg" / "intel.clf.gz"
DEMO_BAG = DATA / "rosbag" / "laser_scan_matcher_demo.bag"
N = 300

pytestmark = pytest.mark.shared


def flaser_lines(path, n):
    """(stamp, ranges, odom) of the first n FLASER lines, parsed here so the test stands alone."""
    out = []
    with gzip.open(path, "rt") as f:
        for line in f:
            if not line.startswith("FLASER"):
                continue
            v = line.split()
            k = int(v[1])
            ranges = np.array(v[2 : 2 + k], dtype=float)
            odom = np.array(v[5 + k : 8 + k], dtype=float)
            out.append((float(v[8 + k]), ranges, odom))
            if len(out) == n:
                break
    return out


@needs_data("freiburg/intel.bag", "freiburg/intel.clf.gz")
def test_intel_bag_matches_its_carmen_log():
    ds = RosbagDataset(INTEL_BAG)
    plan = ds.plan()
    assert (plan.scan_topic, plan.base_frame, plan.scan_frame) == ("/scan", "base_link", "laser")
    assert plan.odometry.startswith("topic /odom")
    scans = list(itertools.islice(ds, N))
    ref = flaser_lines(INTEL_CLF, N)
    assert len(scans) == len(ref) == N
    for s, (stamp, ranges, odom) in zip(scans, ref):
        assert s.stamp == pytest.approx(stamp, abs=2e-6)
        assert s.n_beams == 180
        np.testing.assert_allclose(s.ranges, ranges, atol=1e-6)
        np.testing.assert_allclose(s.odom[:2], odom[:2], atol=2e-6)
        assert math.remainder(s.odom[2] - odom[2], 2 * math.pi) == pytest.approx(0.0, abs=2e-6)
        assert s.angle_min == pytest.approx(-math.pi / 2, abs=1e-6)
        assert s.angle_increment == pytest.approx(math.pi / 179, abs=1e-6)
        assert s.range_max == pytest.approx(80.0)
        np.testing.assert_array_equal(s.laser_offset, np.zeros(3))
    assert ds.summary.topics and ds.summary.duration == pytest.approx(2691.3, abs=0.1)


@needs_data("rosbag/laser_scan_matcher_demo.bag")
def test_laser_scan_matcher_demo_bag_is_refused_with_the_reason():
    with pytest.raises(InputError) as info:
        RosbagDataset(DEMO_BAG)
    text = str(info.value)
    assert str(DEMO_BAG) in text
    assert "index" in text and "C Turtle" in text and "rosbag filter" in text
