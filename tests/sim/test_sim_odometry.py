import numpy as np
import pytest

from coopslam.se2 import relative
from coopslam.sim.odometry import odometry_increments, simulate_odometry
from coopslam.sim.params import OdometryParams

QUIET = dict(scale_error=0.0, heading_drift_deg_per_m=0.0, trans_noise=0.0, heading_noise_deg=0.0, turn_noise=0.0)


def straight(n: int, step: float) -> np.ndarray:
    return np.column_stack((np.arange(n) * step, np.zeros(n), np.zeros(n)))


def test_no_error_reproduces_the_truth():
    true = straight(50, 0.04)
    odom = simulate_odometry(true, OdometryParams(**QUIET), np.random.default_rng(0))
    np.testing.assert_allclose(odom, true, atol=1e-12)


def test_systematic_scale_and_heading_drift():
    p = OdometryParams(**{**QUIET, "scale_error": 0.01, "heading_drift_deg_per_m": 0.5})
    true = straight(1001, 0.01)  # 10 m
    odom = simulate_odometry(true, p, np.random.default_rng(0))
    assert odom[-1, 2] == pytest.approx(np.deg2rad(0.5) * 10.0, rel=1e-9)
    steps = relative(odom[:-1], odom[1:])
    assert np.sum(np.hypot(steps[:, 0], steps[:, 1])) == pytest.approx(10.0 * 1.01, rel=1e-9)


def test_random_noise_statistics():
    p = OdometryParams(**{**QUIET, "trans_noise": 0.01, "heading_noise_deg": 0.2, "turn_noise": 0.05})
    n, d, turn = 40000, 0.04, 0.02
    steps = np.tile([d, 0.0, turn], (n, 1))
    meas = odometry_increments(steps, p, np.random.default_rng(1))
    dlen = np.hypot(meas[:, 0], meas[:, 1]) - d
    dth = meas[:, 2] - turn
    tol = 4 / np.sqrt(2 * n)  # relative standard error of a standard deviation, 4 sigma
    assert np.std(dlen) == pytest.approx(0.01 * np.sqrt(d), rel=tol)
    expected = np.deg2rad(0.2) * np.sqrt(d) + 0.05 * turn
    assert np.std(dth) == pytest.approx(expected, rel=tol)
    assert abs(np.mean(dlen)) < 4 * 0.01 * np.sqrt(d) / np.sqrt(n)
    assert abs(np.mean(dth)) < 4 * expected / np.sqrt(n)
    # The direction of motion is kept: no sideways slip.
    np.testing.assert_allclose(meas[:, 1], 0.0, atol=1e-15)


def test_error_grows_like_a_random_walk():
    p = OdometryParams(**{**QUIET, "heading_noise_deg": 0.1})
    true = straight(101, 0.1)  # 10 m
    finals = [simulate_odometry(true, p, np.random.default_rng(s))[-1, 2] for s in range(300)]
    assert np.std(finals) == pytest.approx(np.deg2rad(0.1) * np.sqrt(10.0), rel=0.2)


def test_seeded_and_deterministic():
    true = straight(20, 0.05)
    a = simulate_odometry(true, OdometryParams(), np.random.default_rng(4))
    b = simulate_odometry(true, OdometryParams(), np.random.default_rng(4))
    c = simulate_odometry(true, OdometryParams(), np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
