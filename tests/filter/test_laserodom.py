"""Laser odometry (scan-to-local-map PL-ICP) on the synthetic room: it follows a drive and a fast turn on
the spot without any odometry, its constant-velocity guess follows the scans (or the stamps), and the
correlative window search places a scan out of step with its neighbours."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import MatcherConfig, preset
from coopslam.filter.laserodom import LaserOdometry
from coopslam.kernels.params import Param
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


def run(truth: np.ndarray, stamps: np.ndarray | None = None, **kw):
    cfg = preset("improved")
    lo = LaserOdometry(cfg.matcher, cfg.map, **kw)
    rng = np.random.default_rng(0)
    stamps = 0.2 * np.arange(len(truth)) if stamps is None else stamps
    out = []
    for t, p in zip(stamps, truth):
        pts, hit = scan_at(p, n_beams=360, usable_range=6.0, sigma=0.005, rng=rng)
        out.append(lo.step(float(t), pts, hit, SENSOR))
    return lo, np.array(out)


# the laser odometry before the window search: no search, the damped guess from the stamps
NO_SEARCH = {"search_xy": 0.0, "search_theta": 0.0, "guess_scans": 0, "velocity_gain": 0.5}


def _errors(truth, est):
    rel = np.array([relative(truth[0], p) for p in truth])  # the odometry frame starts at the first scan
    return np.hypot(*(est[:, :2] - rel[:, :2]).T), np.abs(wrap_angle(est[:, 2] - rel[:, 2]))


@pytest.mark.parametrize("kw", [{}, NO_SEARCH], ids=["window search", "no search"])
def test_follows_a_drive_and_a_fast_turn_without_odometry(kw):
    truth = drive()
    lo, est = run(truth, **kw)
    err, dth = _errors(truth, est)
    assert err.max() < 0.03 and np.degrees(dth.max()) < 1.0, (err.max(), np.degrees(dth.max()))
    assert lo.stats.rejected == 0 and lo.stats.keyframes < len(truth)
    if kw:
        # a turn of 0.4 rad per scan leaves the gate (0.35 rad) of a match from a guess that turns less:
        # without the window search, the heading retries found it
        assert lo.stats.retried > 0
    else:
        assert lo.stats.retried == 0  # the window (±0.4 rad) holds the turn


def test_a_scan_out_of_step_is_placed_by_the_wide_search():
    """One scan (the 20th) 0.9 rad (52 degrees) off the heading of its neighbours, as Intel's log has
    them: beyond the window (0.4 rad), the wide search (0.9 rad) places it and the scans after it."""
    truth = np.array([compose(START, [0.04 * k, 0.0, 0.0]) for k in range(40)])
    truth[20] = compose(truth[20], [0.0, 0.0, -0.9])
    lo, est = run(truth)
    err, dth = _errors(truth, est)
    assert lo.stats.widened >= 1
    assert err.max() < 0.03 and np.degrees(dth.max()) < 1.0, (err.max(), np.degrees(dth.max()))
    lo, est = run(truth, wide_ratio=0.0)  # without it, the odometry loses its way after that scan
    err, dth = _errors(truth, est)
    assert lo.stats.widened == 0 and (err.max() > 0.2 or np.degrees(dth.max()) > 10.0)


def test_the_guess_follows_the_scans():
    truth = drive()
    cfg = preset("improved")
    lo = LaserOdometry(cfg.matcher, cfg.map)
    out = [lo.step(0.2 * k, *scan_at(truth[k], n_beams=360, usable_range=6.0), SENSOR) for k in range(8)]
    np.testing.assert_allclose(relative(out[-1], lo._guess(9.0)), 0.8 * relative(out[-6], out[-1]) / 5, atol=1e-12)
    lo = LaserOdometry(cfg.matcher, cfg.map)
    p0 = lo.step(1.0, *scan_at(truth[0], n_beams=360, usable_range=6.0), SENSOR)
    np.testing.assert_array_equal(lo._guess(5.0), p0)  # one scan: no motion yet


def test_the_guess_follows_the_stamps():
    truth = drive()
    cfg = preset("improved")
    lo = LaserOdometry(cfg.matcher, cfg.map, guess_scans=0, velocity_gain=0.5)  # the guess from the stamps
    lo.step(1.0, *scan_at(truth[0], n_beams=360, usable_range=6.0), SENSOR)
    p1 = lo.step(1.2, *scan_at(truth[1], n_beams=360, usable_range=6.0), SENSOR)
    np.testing.assert_array_equal(lo._guess(1.2), p1)  # a repeated stamp: no motion
    g = lo._guess(1.4)  # 0.2 s later: velocity_gain (0.5) times the motion of the last 0.2 s
    np.testing.assert_allclose(relative(p1, g), 0.5 * p1, atol=1e-12)


def test_laser_odometry_does_not_limit_lines_to_the_mapped_part():
    # its local map's surfaces end where its few key scans stopped seeing them, not where the surfaces
    # end: the filter's line_extension (1 cell in the improved preset) is not applied to it
    cfg = preset("improved")
    assert cfg.matcher.line_extension == 1.0
    odo = LaserOdometry(cfg.matcher, cfg.map)
    assert odo.matcher.params[Param.line_extension] == MatcherConfig().line_extension
    assert odo.matcher.params[Param.line_window] == cfg.matcher.line_window  # the rest as configured
