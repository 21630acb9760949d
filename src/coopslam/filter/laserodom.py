"""Odometry from the laser alone: scan-to-local-map point-to-line ICP.

Each scan is matched (PL-ICP, :mod:`coopslam.kernels.plicp`) against a small occupancy map built from the
last ``window`` key scans. A scan becomes a key scan when the pose moved ``key_distance`` metres or
turned ``key_angle`` radians since the last one; the local map is then rebuilt from the window, so it
forgets what lies behind and the odometry drifts smoothly instead of jumping when the robot comes back
to a place it saw long ago (that is the filter's job). The poses it returns (an odometry frame that
starts at the first scan) feed the particle filter like wheel odometry, through the same motion model.

Each match starts from a damped constant-velocity guess: ``velocity_gain`` times the mean motion per
scan over the last ``guess_scans`` scans (with ``guess_scans`` 0: the mean velocity of the last
``velocity_window`` seconds, over the time since the last scan). Along a corridor a scan pins down little
of the motion along it, so the match stays near its start; an undamped guess then keeps a wrong velocity
for good (on Intel the robot "drove" backwards, or at 1 m/s where it crept at 0.1 m/s), a damped one
lets it die out. Per scan rather than per second because Intel's stamps do not follow the scans: runs
of scans share one stamp, and gaps of 2-3 s between stamps hold one scan's motion.

Before PL-ICP, a correlative window search (:mod:`coopslam.kernels.correlative`) moves the guess to the
best pose of a window of ±``search_xy`` m and ±``search_theta`` rad on a likelihood grid of the local
map: it catches what PL-ICP's capture range misses, chiefly turns on the spot that the guess got wrong.
Where even that best pose scores poorly (below ``wide_ratio`` times the median of the last 50 scans'
scores) the search is repeated over a wide window (±``wide_xy`` m, ±``wide_theta`` rad) and its
result kept if it scores ``wide_gain`` times better: Intel's log has scans out of step with their
neighbours, tens of degrees or up to 0.7 m along a corridor off. If the match fails, it is retried from
headings up to ±0.6 rad around the start and the likeliest result is kept.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..config import MapConfig, MatcherConfig
from ..kernels.correlative import correlative_search, likelihood_grid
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
    widened: int = 0  # scans whose start came from the wide correlative search


class LaserOdometry:
    """Incremental laser odometry (see the module docstring).

    matcher: the scan matcher's settings (its prior weights are ignored: the guess is only a start; and
    its ``line_extension``: the ends of the local map's surfaces are mostly where its few key scans
    stopped seeing them, and with the improved preset's 1 cell Intel broke on seed 2, 0.90 m, against
    0.022 m without), with ``trim_fraction`` instead of its own: trimming the worst residuals drops the
    few points that fix the motion along a corridor, so a match from a guess off by the whole motion (the
    robot starting to move) keeps the guess (Intel at 28 s: 0.6 m driven in 2 s, -0.04 m tracked with 10 %
    trimming, 0.51 m without).
    map_config: cell size and log-odds of the local map.
    gate_xy, gate_theta: a match farther than this from where it started is rejected; if every start
    fails, the guess is kept (counted in ``stats.rejected``).
    search_xy, search_theta: half widths of the correlative window around the guess (m, rad; both 0: no
    search, PL-ICP starts at the guess), in whole cells of the local map and steps of
    ``search_step_theta``; ``search_sigma``: the likelihood grid's blur (m).
    wide_ratio, wide_xy, wide_theta, wide_gain: the wide search for poorly scoring scans (0: none).
    """

    def __init__(self, matcher: MatcherConfig, map_config: MapConfig, window: int = 20, key_distance: float = 0.3,
                 key_angle: float = 0.15, gate_xy: float = 0.6, gate_theta: float = 0.35, velocity_window: float = 1.0,
                 velocity_gain: float = 0.8, trim_fraction: float = 0.0, guess_scans: int = 5,
                 search_xy: float = 0.2, search_theta: float = 0.4, search_step_theta: float = 0.01,
                 search_sigma: float = 0.1, wide_ratio: float = 0.8, wide_xy: float = 0.8, wide_theta: float = 0.9,
                 wide_gain: float = 1.1):
        no_limit = MatcherConfig.model_fields["line_extension"].default
        self.matcher = make_matcher(matcher.model_copy(update={"prior_weight_xy": 0.0, "prior_weight_theta": 0.0,
                                                               "trim_fraction": float(trim_fraction),
                                                               "line_extension": no_limit}), map_config)
        self.velocity_gain = float(velocity_gain)
        self.retry_headings = tuple(float(sgn * a) for a in (0.15, 0.3, 0.45, 0.6) for sgn in (1, -1))
        self.velocity_window = float(velocity_window)
        self.history: deque[tuple[float, np.ndarray]] = deque()  # (stamp, pose), read with guess_scans 0 only
        self.guess_scans = int(guess_scans)
        self.recent: deque[np.ndarray] = deque(maxlen=self.guess_scans + 1)  # poses of the last scans
        res = map_config.resolution
        self.search_half = int(round(float(search_xy) / res))
        n_th = int(round(float(search_theta) / float(search_step_theta)))
        self.search_thetas = np.arange(-n_th, n_th + 1) * float(search_step_theta)
        # headings of the fine search around a wide search's best: ±3 steps (the wide one steps by two)
        self.fine_thetas = self.search_thetas[np.abs(self.search_thetas) <= 3.5 * float(search_step_theta)]
        self.search = self.search_half > 0 or n_th > 0
        self.search_sigma = float(search_sigma)
        self.wide_ratio, self.wide_gain = float(wide_ratio), float(wide_gain)
        self.wide_half = int(round(float(wide_xy) / res))
        n_wide = int(round(float(wide_theta) / (2 * float(search_step_theta))))  # twice the step
        self.wide_thetas = np.arange(-n_wide, n_wide + 1) * (2 * float(search_step_theta))
        self.scores: deque[float] = deque(maxlen=50)  # best window scores of the last scans
        self.grid: tuple[np.ndarray, np.ndarray] | None = None  # likelihood grid of the local map, origin
        self.map_config = map_config
        self.voxel = matcher.voxel
        self.keys: deque[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=int(window))
        self.key_distance, self.key_angle = float(key_distance), float(key_angle)
        self.gate_xy, self.gate_theta = float(gate_xy), float(gate_theta)
        self.pose = np.zeros(3)
        self.maps: MapSet | None = None
        self.stats = LaserOdometryStats()

    def _guess(self, stamp: float) -> np.ndarray:
        """Damped constant velocity: ``velocity_gain`` times the mean motion per scan of the last
        ``guess_scans`` scans; with ``guess_scans`` 0, the mean velocity over the last ``velocity_window``
        seconds, carried over the time since the last scan (one stamp: no motion)."""
        if self.guess_scans > 0:
            p_now = self.recent[-1]
            k = len(self.recent) - 1
            if k <= 0:
                return p_now.copy()
            return compose(p_now, relative(self.recent[0], p_now) * (self.velocity_gain / k))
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
            self._remember(stamp, self.pose)
            return self.pose.copy()
        guess = self._guess(float(stamp))
        new = guess
        match_pts = voxel_subsample(pts[hit], self.voxel)
        found = None
        if match_pts.shape[0] >= 3 and self.search:
            guess = self._search(guess, match_pts)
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
        self._remember(stamp, new)
        last = self.keys[-1][0]
        d = relative(last, self.pose)
        if np.hypot(d[0], d[1]) >= self.key_distance or abs(d[2]) >= self.key_angle:
            self._add_key(pts, hit, sensor)
        return self.pose.copy()

    def _remember(self, stamp: float, pose: np.ndarray) -> None:
        """Keep the pose for the next guess: the last scans' poses, or (``guess_scans`` 0) the stamped
        poses of the last ``velocity_window`` seconds."""
        self.recent.append(pose.copy())
        if self.guess_scans > 0:
            return
        self.history.append((float(stamp), pose.copy()))
        while len(self.history) > 2 and self.history[-1][0] - self.history[1][0] >= self.velocity_window:
            self.history.popleft()

    def _search(self, guess: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """The correlative window search around ``guess`` (then the wide one if it scores poorly)."""
        grid, origin = self.grid
        res = self.map_config.resolution
        start, score, _ = correlative_search(grid, origin, res, pts, guess, self.search_half, self.search_thetas,
                                             0.0, 0.0)
        if (self.wide_ratio > 0 and len(self.scores) >= 10 and self.wide_half + self.wide_thetas.size > 1
                and score < self.wide_ratio * np.median(self.scores)):
            wide, wide_score, _ = correlative_search(grid, origin, res, pts, guess, self.wide_half, self.wide_thetas,
                                                     0.0, 0.0)
            if wide_score > self.wide_gain * score:
                # the wide search's steps are coarse in heading: a small fine search around its best
                start, score, _ = correlative_search(grid, origin, res, pts, wide, 2, self.fine_thetas, 0.0, 0.0)
                self.stats.widened += 1
        self.scores.append(float(score))
        start[2] = (start[2] + np.pi) % (2 * np.pi) - np.pi
        return start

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
        if self.search:
            lo, origin = maps.dense(0, 0)
            sig = self.search_sigma / mc.resolution
            self.grid = (likelihood_grid(lo > mc.occupied_logodds, int(np.ceil(3 * sig)), sig),
                         np.array(origin, dtype=np.float64))
