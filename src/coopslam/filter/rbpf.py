"""The Rao-Blackwellized particle filter (GMapping), reading like the algorithm:

for every processed scan: predict each particle with the motion model, scan-match it against its own
map, weight it by the scan's likelihood at the matched pose, resample when the weights degenerate, and
insert the scan into every particle's map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config, MatcherConfig
from ..mapping.grid import MapSet
from ..mapping.render import draw_scans
from ..se2 import compose, inverse, relative
from ..matching.base import ScanMatcher, make_matcher
from .motion import OdometryMotionModel
from .resampling import Resampler, make_resampler, neff
from .tree import TrajectoryNode, chain

__all__ = ["RBPF", "FilterStats", "voxel_subsample", "select_match_points"]


def voxel_subsample(pts: np.ndarray, voxel: float | None) -> np.ndarray:
    """The first point (in scan order) of each square voxel of side ``voxel`` m, in scan order; all
    points when ``voxel`` is None. float64 (m, 2) in, contiguous float64 (k, 2) out."""
    pts = np.asarray(pts, dtype=np.float64)
    if voxel is None or len(pts) == 0:
        return np.ascontiguousarray(pts)
    cells = np.floor(pts / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    key = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]  # one integer per voxel: a 1-D unique is fast
    _, first = np.unique(key, return_index=True)
    return np.ascontiguousarray(pts[np.sort(first)])


def select_match_points(pts: np.ndarray, hit: np.ndarray, config: MatcherConfig) -> np.ndarray:
    """The endpoints scan matching and weighting use: the hits, one per ``config.voxel`` if that is set."""
    return voxel_subsample(np.asarray(pts, dtype=np.float64)[hit], config.voxel)


@dataclass
class FilterStats:
    updates: int = 0
    resamplings: int = 0
    neff: list[float] = field(default_factory=list)  # normalized Neff/N after each update
    diversity: list[int] = field(default_factory=list)  # distinct parents at each resampling
    match_iterations: list[float] = field(default_factory=list)  # mean over particles, per update
    match_converged: list[float] = field(default_factory=list)  # fraction of particles, per update
    match_used: list[float] = field(default_factory=list)  # fraction of particles whose match was kept
    track_rejected: int = 0  # tracked scans whose match moved too far from the prediction

    def summary(self, n_particles: int) -> dict:
        def stats(v):
            a = np.asarray(v, dtype=np.float64)
            if a.size == 0:
                return None
            return {"mean": float(a.mean()), "min": float(a.min()), "median": float(np.median(a)), "max": float(a.max())}

        return {
            "updates": self.updates,
            "resamplings": self.resamplings,
            "neff_over_n": stats(self.neff),
            "distinct_parents_at_resampling": stats(self.diversity),
            "distinct_parents_fraction": None if not self.diversity else float(np.mean(self.diversity) / n_particles),
            "match_iterations": stats(self.match_iterations),
            "match_converged_fraction": stats(self.match_converged),
            "match_used_fraction": stats(self.match_used),
            "tracked_matches_rejected": self.track_rejected,
        }


class RBPF:
    """N particles, each a pose, a log-weight, a trajectory-tree node and a map in a shared :class:`MapSet`."""

    def __init__(self, config: Config, rng: np.random.Generator,
                 matcher: ScanMatcher | None = None, resampler: Resampler | None = None):
        self.config = config
        self.rng = rng
        n = config.filter.particles
        self.n = n
        self.motion = OdometryMotionModel(config.motion)
        self.matcher = matcher or make_matcher(config.matcher, config.map)
        self.resampler = resampler or make_resampler(config.resampler)
        self.maps = MapSet(n, config.map.resolution, config.map.tile_size)
        self.poses = np.zeros((n, 3))
        self.logw = np.zeros(n)
        self.nodes: list[TrajectoryNode | None] = [None] * n
        self.stats = FilterStats()
        self._odom: np.ndarray | None = None  # odometry at the last prediction
        self.anchor = self.poses.copy()  # poses at the last processed scan (tracking refers to them)
        self._since = np.zeros(3)  # noise-free motion since the last processed scan

    @property
    def weights(self) -> np.ndarray:
        """Normalized weights, GMapping's way: exp((l - lmax) / (obs_gain * N))."""
        gain = 1.0 / (self.config.filter.obs_gain * self.n)
        w = np.exp(gain * (self.logw - self.logw.max()))
        return w / w.sum()

    @property
    def best(self) -> int:
        return int(np.argmax(self.logw))

    def predict(self, odom: np.ndarray | None, scale: float | None = None) -> None:
        """Move every particle by one motion step, drawn from the motion model: from the last odometry
        reading to ``odom`` (3,), with the noise times ``scale`` (None: 1). Like GMapping, called for
        every odometry reading (every input scan), so the noise adds up step by step, not in one draw per
        processed scan."""
        if self.stats.updates == 0:  # before the first processed scan the particles stay at the start
            self._odom = None if odom is None else np.array(odom, dtype=np.float64)
            return
        if odom is not None:
            if self._odom is not None:
                self._since = compose(self._since, relative(self._odom, odom))
                self.poses = self.motion.sample(self.poses, self._odom, odom, self.rng, 1.0 if scale is None else scale)
            self._odom = np.array(odom, dtype=np.float64)

    def process(self, index: int, odom: np.ndarray | None, sensor: np.ndarray, pts: np.ndarray, hit: np.ndarray,
                initial_pose: np.ndarray | None = None, scale: float | None = None) -> None:
        """Process one scan: endpoints ``pts`` float64 (m, 2) in the base frame (``hit`` False where only
        free space is known), laser origin ``sensor`` (2,). First the last motion step is predicted
        (:meth:`predict` with ``odom`` and ``scale``; ``odom`` None: already predicted)."""
        mc = self.config.map
        if self.stats.updates == 0:  # first scan: every particle starts at the origin (or a given pose)
            if initial_pose is not None:
                self.poses[:] = initial_pose
            self._odom = None if odom is None else np.array(odom, dtype=np.float64)
        else:
            self.predict(odom, scale)
            match_pts = self.match_points(pts, hit)
            if match_pts.shape[0] >= 3:
                # each particle moved by the noise-free motion
                expected = compose(self.anchor, self._since)
                r = self.matcher.match_all(self.maps.tables, self.maps.data, self.maps.geom, self.poses, sensor,
                                           match_pts, expected)
                self.poses = r.poses
                self.logw += r.loglik
                self.stats.match_iterations.append(float(r.iterations.mean()))
                self.stats.match_converged.append(float(r.converged.mean()))
                self.stats.match_used.append(float(r.used_match.mean()))
            w = self.weights
            self.stats.neff.append(neff(w) / self.n)
            parents = self.resampler.resample(w, self.rng)
            if parents is not None:
                self.stats.resamplings += 1
                self.stats.diversity.append(int(np.unique(parents).size))
                self._replace(parents)
                self.logw = np.zeros(self.n)
        self.maps.prepare(self.poses, sensor, pts)
        for k in range(self.n):
            self.maps.insert(k, self.poses[k], sensor, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max,
                             mc.free_margin, mc.filter_free_space)
            self.nodes[k] = TrajectoryNode(self.poses[k].copy(), index, self.nodes[k])
        self.anchor = self.poses.copy()
        self._since = np.zeros(3)
        self.stats.updates += 1

    def reanchor(self, indices: np.ndarray, history: np.ndarray, scans: list) -> None:
        """Go on from a corrected trajectory: ``history`` (n, 3), the best particle's poses of its processed
        scans ``indices`` (n,), moved, with those scans (``scans``: (sensor, endpoints, hit), base frame).
        Every particle's map becomes the one map drawn at ``history``; every particle is moved by the
        best particle's correction (so their spread stays) and shares that history."""
        mc = self.config.map
        history = np.asarray(history, dtype=np.float64)
        best = self.best
        correction = compose(history[-1], inverse(self.poses[best]))
        self.maps = draw_scans(scans, history, mc, free_space=mc.filter_free_space, n_maps=self.n)
        self.maps.resample(np.zeros(self.n, np.int64))  # every particle on map 0's tiles
        self.poses = compose(correction, self.poses).reshape(-1, 3)
        self.poses[best] = history[-1]
        node = None
        for k, pose in zip(indices[:-1], history[:-1]):
            node = TrajectoryNode(pose.copy(), int(k), node)
        self.nodes = [TrajectoryNode(self.poses[k].copy(), int(indices[-1]), node) for k in range(self.n)]
        self.anchor = self.poses.copy()

    def release_maps(self) -> None:
        """Free the particles' maps (an empty map set takes their place): for after the last scan."""
        self.maps = MapSet(self.n, self.config.map.resolution, self.config.map.tile_size)

    def _replace(self, parents: np.ndarray) -> None:
        """Particle k becomes a copy of particle ``parents[k]``: pose, trajectory node and map (shared tiles)."""
        self.poses = self.poses[parents]
        self.nodes = [self.nodes[p] for p in parents]
        self.maps.resample(parents)

    def match_points(self, pts: np.ndarray, hit: np.ndarray) -> np.ndarray:
        """:func:`select_match_points` with this filter's matcher settings."""
        return select_match_points(pts, hit, self.config.matcher)

    def track(self, guess: np.ndarray, sensor: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Locate a scan that is not processed: scan-match it against the best particle's map, starting
        from ``guess``, its pose relative to that particle's pose at the last processed scan (nothing is
        inserted). Returns the matched pose in the same relative form; the guess if matching failed or
        moved farther from it than the track gate."""
        b = self.best
        fc = self.config.filter
        pred = compose(self.anchor[b], guess)
        r = self.matcher.match(self.maps.tables[b], self.maps.data, self.maps.geom, pred, sensor, pts)
        guess = np.asarray(guess, dtype=np.float64)
        if not r.used_match:
            return guess
        d = relative(pred, r.pose)
        if np.hypot(d[0], d[1]) > fc.track_gate_xy or abs(d[2]) > fc.track_gate_theta:
            self.stats.track_rejected += 1
            return guess
        return relative(self.anchor[b], r.pose)

    def best_path(self) -> tuple[np.ndarray, np.ndarray]:
        """Processed-scan indices and poses of the best particle, oldest first."""
        return chain(self.nodes[self.best])
