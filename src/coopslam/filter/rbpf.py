"""The Rao-Blackwellized particle filter (GMapping), reading like the algorithm:

for every processed scan: predict each particle with the motion model, scan-match it against its own
map, weight it by the scan's likelihood at the matched pose, resample when the weights degenerate, and
insert the scan into every particle's map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..mapping.grid import MapSet
from ..se2 import compose, relative
from ..matching.base import ScanMatcher, make_matcher
from .motion import OdometryMotionModel
from .resampling import Resampler, make_resampler, neff
from .tree import TrajectoryNode, chain

__all__ = ["RBPF", "FilterStats"]


@dataclass
class FilterStats:
    updates: int = 0
    resamplings: int = 0
    neff: list[float] = field(default_factory=list)  # normalized Neff/N after each update
    diversity: list[int] = field(default_factory=list)  # distinct parents at each resampling
    match_iterations: list[float] = field(default_factory=list)  # mean over particles, per update
    match_converged: list[float] = field(default_factory=list)  # fraction of particles, per update
    match_used: list[float] = field(default_factory=list)  # fraction of particles whose match was kept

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
        self._odom: np.ndarray | None = None  # odometry at the last processed scan

    @property
    def weights(self) -> np.ndarray:
        """Normalized weights, GMapping's way: exp((l - lmax) / (obs_gain * N))."""
        gain = 1.0 / (self.config.filter.obs_gain * self.n)
        w = np.exp(gain * (self.logw - self.logw.max()))
        return w / w.sum()

    @property
    def best(self) -> int:
        return int(np.argmax(self.logw))

    def process(self, index: int, odom: np.ndarray, sensor: np.ndarray, pts: np.ndarray, hit: np.ndarray,
                initial_pose: np.ndarray | None = None) -> None:
        """Process one scan: endpoints ``pts`` float64 (m, 2) in the base frame (``hit`` False where only
        free space is known), laser origin ``sensor`` (2,), robot odometry ``odom`` (3,)."""
        mc = self.config.map
        if self._odom is None:  # first scan: every particle starts at the origin (or a given pose)
            if initial_pose is not None:
                self.poses[:] = initial_pose
        else:
            self.poses = self.motion.sample(self.poses, self._odom, odom, self.rng)
            match_pts = pts[hit]
            if match_pts.shape[0] >= 3:
                r = self.matcher.match_all(self.maps.tables, self.maps.data, self.maps.geom, self.poses, sensor, match_pts)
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
                self.poses = self.poses[parents]
                self.nodes = [self.nodes[p] for p in parents]
                self.maps.resample(parents)
                self.logw = np.zeros(self.n)
        self._odom = np.array(odom, dtype=np.float64)
        self.maps.prepare(self.poses, sensor, pts)
        for k in range(self.n):
            self.maps.insert(k, self.poses[k], sensor, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max)
            self.nodes[k] = TrajectoryNode(self.poses[k].copy(), index, self.nodes[k])
        self.stats.updates += 1

    def track(self, odom: np.ndarray, sensor: np.ndarray, pts: np.ndarray) -> tuple[int, np.ndarray]:
        """Locate a scan that is not processed: predict the best particle's pose by odometry from its
        last processed scan, scan-match against its map (nothing is inserted). Returns that processed
        scan's index and the scan's pose relative to the particle's pose there."""
        b = self.best
        pred = compose(self.poses[b], relative(self._odom, odom))
        r = self.matcher.match(self.maps.tables[b], self.maps.data, self.maps.geom, pred, sensor, pts)
        pose = r.pose if r.used_match else pred
        return self.nodes[b].index, relative(self.poses[b], pose)

    def best_path(self) -> tuple[np.ndarray, np.ndarray]:
        """Processed-scan indices and poses of the best particle, oldest first."""
        return chain(self.nodes[self.best])
