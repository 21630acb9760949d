"""The odometry motion model: exact composition without noise, sample statistics = the documented formula."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import MotionConfig
from coopslam.filter.motion import OdometryMotionModel
from coopslam.se2 import compose, relative, wrap_angle

ODOM_FROM = np.array([2.0, -1.0, 0.7])
# distinct coefficients, so a swapped pair shows
NOISY = MotionConfig(trans_from_trans=0.1, trans_from_rot=0.05, rot_from_trans=0.2, rot_from_rot=0.3, lateral_factor=0.3)


def test_zero_noise_is_exact_odometry_composition(rng):
    model = OdometryMotionModel(MotionConfig(trans_from_trans=0, trans_from_rot=0, rot_from_trans=0, rot_from_rot=0))
    poses = np.column_stack((rng.uniform(-5, 5, 7), rng.uniform(-5, 5, 7), rng.uniform(-np.pi, np.pi, 7)))
    odom_to = np.array([2.5, -0.6, 1.2])
    out = model.sample(poses, ODOM_FROM, odom_to, rng)
    inc = relative(ODOM_FROM, odom_to)
    np.testing.assert_allclose(out, compose(poses, inc), atol=1e-12)
    # a particle at the odometry pose follows the odometry exactly
    np.testing.assert_allclose(model.sample(ODOM_FROM[None, :], ODOM_FROM, odom_to, rng)[0], odom_to, atol=1e-12)
    np.testing.assert_array_equal(poses.shape, out.shape)


def _expected_std(c: MotionConfig, dx, dy, dth):
    sxy = c.lateral_factor * c.trans_from_trans
    return np.array([
        c.trans_from_trans * abs(dx) + c.trans_from_rot * abs(dth) + sxy * abs(dy),
        c.trans_from_trans * abs(dy) + c.trans_from_rot * abs(dth) + sxy * abs(dx),
        c.rot_from_rot * abs(dth) + c.rot_from_trans * np.hypot(dx, dy),
    ])


@pytest.mark.parametrize("inc", [(0.4, -0.1, 0.25), (0.5, 0.0, 0.0), (0.0, 0.0, -0.6), (0.0, 0.3, 0.0)],
                         ids=["mixed", "forward", "turn", "sideways"])
def test_sample_std_matches_documented_formula(inc):
    rng = np.random.default_rng(42)
    n = 200_000
    particle = np.array([-1.0, 3.0, -2.0])  # noise is drawn in the particle's frame
    odom_to = compose(ODOM_FROM, inc)
    out = OdometryMotionModel(NOISY).sample(np.tile(particle, (n, 1)), ODOM_FROM, odom_to, rng)
    seen = relative(particle, out)
    seen[:, 2] = wrap_angle(seen[:, 2] - inc[2]) + inc[2]
    want = _expected_std(NOISY, *inc)
    np.testing.assert_allclose(seen.std(axis=0), want, rtol=0.01, atol=1e-12)
    np.testing.assert_allclose(seen.mean(axis=0), inc, atol=4 * want.max() / np.sqrt(n) + 1e-12)
    corr = np.corrcoef(seen[:, [i for i in range(3) if want[i] > 0]].T)
    assert np.all(np.abs(corr[np.triu_indices_from(corr, 1)]) < 0.01)  # independent components


def test_same_seed_same_samples():
    poses = np.zeros((50, 3))
    odom_to = compose(ODOM_FROM, [0.3, 0.1, 0.2])
    a = OdometryMotionModel(NOISY).sample(poses, ODOM_FROM, odom_to, np.random.default_rng(5))
    b = OdometryMotionModel(NOISY).sample(poses, ODOM_FROM, odom_to, np.random.default_rng(5))
    c = OdometryMotionModel(NOISY).sample(poses, ODOM_FROM, odom_to, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
