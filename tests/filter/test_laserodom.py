"""Laser odometry (scan-to-local-map PL-ICP) on the synthetic room: it follows a drive and a fast turn on
the spot without any odometry, and its constant-velocity guess follows the stamps."""

from __future__ import annotations

import numpy as np

from coopslam.config import preset
from coopslam.filter.laserodom import LaserOdometry
from coopslam.se2 import compose, relative, wrap_angle
from tests.synthetic import SENSOR, scan_at

START = np.array([-2.0, 0.6, 0.0])


def drive() -> np.ndarray:
    """Truth: 30 steps of 4 cm east (5 scans/s), then 6 turns of 0.4 rad on the spot, then 10 steps on."""
    poses = [START]
    for k in range(46):
        step = [0.0, 0.0, 0.4] if 30 <= k < 36 else [0.04, 0.0, 0.0]
        poses.append(compose(poses[-1], step))
    return np.array(poses)


def run(truth: np.ndarray, stamps: np.ndarray | None = None):
    cfg = preset("improved")
    lo = LaserOdometry(cfg.matcher, cfg.map)
    rng = np.random.default_rng(0)
    stamps = 0.2 * np.arange(len(truth)) if stamps is None else stamps
    out = []
    for t, p in zip(stamps, truth):
        pts, hit = scan_at(p, n_beams=360, usable_range=6.0, sigma=0.005, rng=rng)
        out.append(lo.step(float(t), pts, hit, SENSOR))
    return lo, np.array(out)


def test_follows_a_drive_and_a_fast_turn_without_odometry():
    truth = drive()
    lo, est = run(truth)
    rel = np.array([relative(truth[0], p) for p in truth])  # the odometry frame starts at the first scan
    err = np.hypot(*(est[:, :2] - rel[:, :2]).T)
    dth = np.abs(wrap_angle(est[:, 2] - rel[:, 2]))
    assert err.max() < 0.03 and np.degrees(dth.max()) < 1.0, (err.max(), np.degrees(dth.max()))
    # a turn of 0.4 rad per scan leaves the gate (0.35 rad) of a match from a guess that turns less:
    # the heading retries found it
    assert lo.stats.retried > 0 and lo.stats.rejected == 0
    assert lo.stats.keyframes < len(truth)


def test_the_guess_follows_the_stamps():
    truth = drive()
    cfg = preset("improved")
    lo = LaserOdometry(cfg.matcher, cfg.map)
    lo.step(1.0, *scan_at(truth[0], n_beams=360, usable_range=6.0), SENSOR)
    p1 = lo.step(1.2, *scan_at(truth[1], n_beams=360, usable_range=6.0), SENSOR)
    np.testing.assert_array_equal(lo._guess(1.2), p1)  # a repeated stamp: no motion
    g = lo._guess(1.4)  # 0.2 s later: velocity_gain (0.5) times the motion of the last 0.2 s
    np.testing.assert_allclose(relative(p1, g), 0.5 * p1, atol=1e-12)
