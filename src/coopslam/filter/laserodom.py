"""Odometry from the laser alone: scan-to-local-map point-to-line ICP.

Each scan is matched (PL-ICP, :mod:`coopslam.kernels.icp`) against a small occupancy map built from the
last ``window`` key scans. A scan becomes a key scan when the pose moved ``key_distance`` metres or
turned ``key_angle`` radians since the last one; the local map is then rebuilt from the window, so it
forgets what lies behind and the odometry drifts smoothly instead of jumping when the robot comes back
to a place it saw long ago (that is the filter's job). The poses it returns (an odometry frame that
starts at the first scan) feed the particle filter like wheel odometry, through the same motion model.

Each match starts from a damped constant-velocity guess: ``velocity_gain`` times the mean velocity of
the last ``velocity_window`` seconds, over the time since the last scan. Along a corridor a scan pins
down little of the motion along it, so the match stays near its start; an undamped guess then keeps a
wrong velocity for good (on Intel the robot "drove" backwards, or at 1 m/s where it crept at 0.1 m/s),
a damped one lets it die out. If the match from the guess fails, it is retried from headings up to
±0.6 rad around it (a turn on the spot that the guess missed) and the likeliest result is kept.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..config import MapConfig, MatcherConfig
from ..mapping.grid import MapSet
from ..matching.base import make_matcher
from ..se2 import compose, relative
from .rbpf import voxel_subsample

__all__ = ["LaserOdometry", "LaserOdometryStats"]


@dataclass
class LaserOdometryStats:
    scans: int = 0
    keyframes: int = 0
    rejected: int = 0  # scans whose match failed or left the gate: the constant-velocity guess was kept
    retried: int = 0  # scans matched only from a heading other than the guess's


class LaserOdometry:
    """Incremental laser odometry (see the module docstring).

    matcher: the scan matcher's settings (its prior weights are ignored: the guess is only a start), with
    ``trim_fraction`` instead of its own: trimming the worst residuals drops the few points that fix the
    motion along a corridor, so a match from a guess off by the whole motion (the robot starting to move)
    keeps the guess (Intel at 28 s: 0.6 m driven in 2 s, -0.04 m tracked with 10 % trimming, 0.51 m without).
    map_config: cell size and log-odds of the local map.
    gate_xy, gate_theta: a match farther than this from where it started is rejected; if every start
    fails, the guess is kept (counted in ``stats.rejected``).
    """

    def __init__(self, matcher: MatcherConfig, map_config: MapConfig, window: int = 20, key_distance: float = 0.3,
                 key_angle: float = 0.15, gate_xy: float = 0.6, gate_theta: float = 0.35, velocity_window: float = 1.0,
                 velocity_gain: float = 0.5, trim_fraction: float = 0.0):
        self.matcher = make_matcher(matcher.model_copy(update={"prior_weight_xy": 0.0, "prior_weight_theta": 0.0,
                                                               "trim_fraction": float(trim_fraction)}), map_config)
        self.velocity_gain = float(velocity_gain)
        self.retry_headings = tuple(float(sgn * a) for a in (0.15, 0.3, 0.45, 0.6) for sgn in (1, -1))
        self.velocity_window = float(velocity_window)
        self.history: deque[tuple[float, np.ndarray]] = deque()
        self.map_config = map_config
        self.voxel = matcher.voxel
        self.keys: deque[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=int(window))
        self.key_distance, self.key_angle = float(key_distance), float(key_angle)
        self.gate_xy, self.gate_theta = float(gate_xy), float(gate_theta)
        self.pose = np.zeros(3)
        self.maps: MapSet | None = None
        self.stats = LaserOdometryStats()

    def _guess(self, stamp: float) -> np.ndarray:
        """Damped constant velocity: ``velocity_gain`` times the mean velocity over the last
        ``velocity_window`` seconds, carried over the time since the last scan (one stamp: no motion)."""
        t_now, p_now = self.history[-1]
        t_old, p_old = self.history[0]
        if t_now - t_old <= 1e-6:
            return p_now.copy()
        inc = relative(p_old, p_now) * (self.velocity_gain * max(stamp - t_now, 0.0) / (t_now - t_old))
        return compose(p_now, inc)

    def step(self, stamp: float, pts: np.ndarray, hit: np.ndarray, sensor: np.ndarray) -> np.ndarray:
        """The pose (x, y, theta) of the scan at ``stamp`` with endpoints ``pts`` (base frame, ``hit``
        False for free-space-only beams), laser origin ``sensor``; call once per scan, in order."""
        self.stats.scans += 1
        if self.maps is None:
            self._add_key(pts, hit, sensor)
            self.history.append((float(stamp), self.pose.copy()))
            return self.pose.copy()
        guess = self._guess(float(stamp))
        new = guess
        match_pts = voxel_subsample(pts[hit], self.voxel)
        found = None
        if match_pts.shape[0] >= 3:
            # from the guess first; if that fails, from headings around it (a turn on the spot that the
            # constant-velocity guess missed), keeping the likeliest match that stays inside the gate
            for dth in (0.0,) + self.retry_headings:
                start = compose(guess, np.array([0.0, 0.0, dth]))
                r = self.matcher.match(self.maps.tables[0], self.maps.data, self.maps.geom, start, sensor, match_pts)
                d = relative(start, r.pose)
                if r.used_match and np.hypot(d[0], d[1]) <= self.gate_xy and abs(d[2]) <= self.gate_theta:
                    if found is None or r.loglik > found.loglik:
                        found = r
                    if dth == 0.0:
                        break
            if found is not None and found is not r:
                self.stats.retried += 1
        if found is None:
            self.stats.rejected += 1
        else:
            new = found.pose
        self.pose = new
        self.history.append((float(stamp), new.copy()))
        while len(self.history) > 2 and self.history[-1][0] - self.history[1][0] >= self.velocity_window:
            self.history.popleft()
        last = self.keys[-1][0]
        d = relative(last, self.pose)
        if np.hypot(d[0], d[1]) >= self.key_distance or abs(d[2]) >= self.key_angle:
            self._add_key(pts, hit, sensor)
        return self.pose.copy()

    def _add_key(self, pts, hit, sensor) -> None:
        self.keys.append((self.pose.copy(), np.ascontiguousarray(pts), np.ascontiguousarray(hit),
                          np.ascontiguousarray(sensor, dtype=np.float64)))
        self.stats.keyframes += 1
        mc = self.map_config
        maps = MapSet(1, mc.resolution, mc.tile_size)
        for pose, p, h, s in self.keys:
            maps.prepare(pose[None, :], s, p)
        for pose, p, h, s in self.keys:
            maps.insert(0, pose, s, p, h, mc.l_occ, mc.l_free, mc.l_min, mc.l_max, mc.free_margin)
        self.maps = maps
