import numpy as np
import pytest

from coopslam.filter.odomscale import MAX_ERROR, MIN_DISTANCE, OdometryScale
from coopslam.se2 import compose


def drive(steps: np.ndarray, start=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Poses (n + 1, 3) chained from ``start`` by the relative steps (n, 3)."""
    poses = [np.asarray(start, dtype=np.float64)]
    for s in steps:
        poses.append(compose(poses[-1], s))
    return np.array(poses)


def learn_all(est: OdometryScale, raw: np.ndarray, matched: np.ndarray) -> list[float]:
    out = []
    for k in range(1, len(raw)):
        est.learn(raw[k - 1], raw[k], matched[k - 1], matched[k])
        out.append(est.scale)
    return out


def test_a_straight_drive_learns_the_odometry_error_once_it_has_gone_far_enough():
    true = np.tile([0.5, 0.0, 0.0], (30, 1))
    matched = drive(true, (1.0, 2.0, 0.7))
    raw = drive(true * [1.05, 1.0, 1.0], (-3.0, 4.0, 0.7))  # the odometry's own frame, 5 % long
    est = OdometryScale()
    scales = learn_all(est, raw, matched)
    before = int(np.ceil(MIN_DISTANCE / (0.5 * 1.05))) - 1  # steps before the minimum distance is reached
    assert scales[:before] == [1.0] * before
    assert scales[-1] == pytest.approx(1 / 1.05, abs=1e-12)
    assert est.as_dict() == {"scale": est.scale, "learnt_over_m": pytest.approx(30 * 0.525)}


def test_turns_and_short_steps_teach_nothing():
    est = OdometryScale()
    turning = drive(np.tile([0.5, 0.0, 0.3], (30, 1)))
    short = drive(np.tile([0.1, 0.0, 0.0], (100, 1)))
    learn_all(est, turning, drive(np.tile([0.4, 0.0, 0.3], (30, 1))))
    learn_all(est, short, short * 0.5)
    assert (est.scale, est.distance_m) == (1.0, 0.0)


def test_sideways_jitter_of_the_matches_is_not_travel():
    rng = np.random.default_rng(3)
    true = np.tile([0.5, 0.0, 0.0], (200, 1))
    raw = drive(true)
    matched = raw.copy()
    matched[:, 1] += rng.normal(0, 0.03, len(raw))  # the best particle's jitter across the way
    est = OdometryScale()
    learn_all(est, raw, matched)
    # the length of each jittered step would read about 0.4 % long
    assert est.scale == pytest.approx(1.0, abs=2e-4)


def test_the_scale_is_held_within_its_bound():
    true = np.tile([0.5, 0.0, 0.0], (30, 1))
    est = OdometryScale()
    learn_all(est, drive(true * [1.5, 1.0, 1.0]), drive(true))
    assert est.scale == 1.0 - MAX_ERROR


def test_apply_scales_each_step_by_the_scale_of_its_time():
    est = OdometryScale()
    raw = drive(np.array([[1.0, 0.0, np.pi / 2], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), (5.0, 5.0, 0.0))
    assert np.array_equal(est.apply(raw[0]), raw[0])
    assert est.apply(raw[1]) == pytest.approx(raw[1])
    est.scale = 0.5
    assert est.apply(raw[2]) == pytest.approx([6.0, 5.5, np.pi / 2])  # half of 1 m, heading untouched
    est.scale = 2.0
    assert est.apply(raw[3]) == pytest.approx([6.0, 7.5, np.pi / 2])
