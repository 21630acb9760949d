"""Loop closure: a processed scan searched for in earlier submaps near it, verified, and confirmed.

For a new node, every finished submap whose scans lie ``loop_min_gap_nodes`` or more back and whose
centre lies within ``loop_radius`` of the node's current estimate is a candidate (nearest first, at
most ``loop_candidates``), where it covers the node: at least ``loop_min_coverage`` of the node's
endpoints, at its estimate, fall where the submap's scans saw anything. A submap that does not cover
where the robot is cannot be a revisit, however well the scan fits elsewhere in it (the next aisle of
a hen house fits perfectly). Each is searched in three steps:

1. **Search.** A branch-and-bound correlative search (:class:`~coopslam.matching.correlative.FastCorrelativeMatcher`)
   over a window around where the node's estimate puts the scan in the submap. The window grows with
   the filter's travel between the two, never shortened through a loop already closed: a wrong loop
   would narrow the searches after it round its wrong estimate. ``loop_window_xy`` and
   ``loop_window_theta`` are (at least, per metre, at most).
   The best pose must score ``loop_min_score`` (the mean likelihood under the scan's endpoints), and be
   unique: the best pose ``loop_unique_radius`` or farther from it must score under
   ``loop_unique_ratio`` times as much. A place that only looks like another (the next aisle of a hen
   house, the next bay of cages, a corridor's other end) has a second peak as high as the first.
2. **Verification.** PL-ICP refines the pose against the submap's fine map; it must hold on to the
   scan and stay within two search cells (and 3 degrees) of the search's pose. Its information J^T J is the edge's,
   scaled to the residuals' variance (``match_sigma``), turned into the edge's frame, with any
   direction the scan hardly holds (a corridor's axis: under ``loop_degenerate_ratio`` of the strong
   one) taken out, since there the search's pose is a guess; and it claims at most ``loop_sigma``.
3. **Confirmation.** A match counts only once another match of a scan at most
   ``loop_confirm_nodes`` away agrees with it: the cycle through both matches and the filter's steps
   between their scans must close within a tolerance that grows with the steps' length.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numba
import numpy as np

from ..config import Config
from ..filter.rbpf import select_match_points, voxel_subsample
from ..matching.base import make_matcher
from ..se2 import compose, inverse, relative, wrap_angle
from .graph import information_in_pose_frame
from .submaps import Submap, SubmapViews

__all__ = ["LoopMatch", "LoopSearch", "LoopStats"]

# the cycle of two matches must close within this, plus a share of the filter's steps between them
CONFIRM_XY = 0.15  # m
CONFIRM_XY_PER_M = 0.02
CONFIRM_THETA = np.radians(2.0)
CONFIRM_THETA_PER_M = np.radians(0.1)
MIN_SEARCH_POINTS = 10
VERIFY_THETA = 0.05  # rad: PL-ICP may turn the search's pose this far (a few of its heading steps)


@dataclass(frozen=True, eq=False)
class LoopMatch:
    """Node ``b`` found in submap ``submap``: its pose ``z`` seen from the submap's anchor node ``a``,
    with information ``info`` (3 x 3, in z's frame) and the search's ``score``."""

    submap: int
    a: int
    b: int
    z: np.ndarray
    info: np.ndarray
    score: float


@dataclass
class LoopStats:
    searched: int = 0  # node-submap pairs searched
    not_covered: int = 0  # the submap did not cover the node's estimate
    below_score: int = 0  # the search's best pose scored under loop_min_score
    ambiguous: int = 0  # ... or a second peak scored nearly as high
    not_verified: int = 0  # PL-ICP let go or moved away from the search's pose
    found: int = 0  # matches that passed
    confirmed: int = 0  # ... and that another match agreed with
    search_seconds: float = 0.0
    window_xy: list[float] = field(default_factory=list)  # the windows searched (m)

    def as_dict(self) -> dict:
        w = np.asarray(self.window_xy)
        return {"searched": self.searched, "not_covered": self.not_covered, "below_score": self.below_score, "ambiguous": self.ambiguous,
                "not_verified": self.not_verified,
                "found": self.found, "confirmed": self.confirmed, "search_seconds": self.search_seconds,
                "window_xy_m": None if w.size == 0 else {"min": float(w.min()), "median": float(np.median(w)),
                                                         "max": float(w.max())}}


class LoopSearch:
    """The search, verification and confirmation of loop matches (module docstring)."""

    def __init__(self, config: Config):
        self.config = config
        self.bc = config.backend
        # PL-ICP with the filter's settings, but saying only what the scan says: no pull towards a
        # prediction, no coarse start (the search gave the start)
        self.matcher = make_matcher(config.matcher.model_copy(update={
            "kind": "plicp", "prior_weight_xy": 0.0, "prior_weight_theta": 0.0, "coarse_refinements": 0}), config.map)
        self.stats = LoopStats()
        bc = self.bc
        self.views = SubmapViews(config.map, bc.search_resolution, bc.search_sigma, bc.search_radius, bc.search_depth)
        self._threads = numba.get_num_threads()
        self._pool: ThreadPoolExecutor | None = None  # started at the first node with two candidates
        self._recent: list[LoopMatch] = []  # found matches that may still confirm or be confirmed
        self._confirmed: set[int] = set()  # ids of the recent matches already handed out

    def candidates(self, n: int, estimates: np.ndarray, submaps: list[Submap]) -> list[Submap]:
        """The submaps node ``n`` is searched in: far enough back, centre near its estimate, nearest first.
        ``estimates``: every node's current pose (n + 1, 3)."""
        bc = self.bc
        near = [s for s in submaps if s.searchable and n - s.last >= bc.loop_min_gap_nodes]
        if not near:
            return []
        # each submap's centre, in its anchor's frame, carried to where the anchor is now
        anchor_poses = np.array([s.anchor_pose for s in near])
        centres = np.column_stack((np.array([s.centre for s in near]), np.zeros(len(near))))
        local = relative(anchor_poses, centres)
        local[:, 2] = 0.0
        now = compose(estimates[np.array([s.anchor for s in near])], local).reshape(-1, 3)
        d = np.hypot(now[:, 0] - estimates[n, 0], now[:, 1] - estimates[n, 1])
        order = np.lexsort((np.array([s.index for s in near]), d))  # nearest first, then the older
        return [near[i] for i in order if d[i] <= bc.loop_radius][: bc.loop_candidates]

    def search(self, n: int, scan, estimates: np.ndarray, submaps: list[Submap], chain: np.ndarray,
               travel: np.ndarray) -> list[LoopMatch]:
        """Search node ``n`` (its ``scan``: sensor, endpoints, hit) in its candidate submaps; returns the
        matches confirmed by this search (this node's, and earlier ones it agreed with).
        ``estimates``: every node's current pose (n + 1, 3); ``chain``: the filter's poses of the nodes (k, 3),
        ``travel``: its cumulative travel (k,)."""
        cands = self.candidates(n, estimates, submaps)
        if not cands:
            return []
        bc = self.bc
        sensor, pts, hit = scan
        sensor = np.asarray(sensor, dtype=np.float64)
        pts = select_match_points(pts, hit, self.config.matcher)
        far = np.hypot(pts[:, 0] - sensor[0], pts[:, 1] - sensor[1]) <= bc.search_range
        # about one endpoint per search cell: the grid it is scored on is no finer
        probe = np.ascontiguousarray(voxel_subsample(pts[far], bc.search_resolution))
        if probe.shape[0] < MIN_SEARCH_POINTS:
            return []
        here = estimates[n]
        covered = []  # (submap, start pose, window xy, window theta) of the candidates that cover the node
        for s in cands:
            self.stats.searched += 1
            d = float(abs(travel[n] - travel[s.anchor]))
            wxy = float(np.clip(bc.loop_window_xy[0] + bc.loop_window_xy[1] * d, bc.loop_window_xy[0],
                                bc.loop_window_xy[2]))
            wth = float(np.clip(bc.loop_window_theta[0] + bc.loop_window_theta[1] * d, bc.loop_window_theta[0],
                                bc.loop_window_theta[2]))
            self.stats.window_xy.append(wxy)
            start = compose(s.anchor_pose, relative(estimates[s.anchor], here))
            if s.coverage(start, pts) < bc.loop_min_coverage:
                self.stats.not_covered += 1
                continue
            covered.append((s, start, wxy, wth))
        t0 = time.perf_counter()
        results = self._correlative(probe, covered)
        self.stats.search_seconds += time.perf_counter() - t0
        out: list[LoopMatch] = []
        for (s, _, _, _), found in zip(covered, results):
            if found is None:
                self.stats.below_score += 1
                continue
            if found.rival:
                self.stats.ambiguous += 1
                continue
            match = self._verify(s, n, found.pose, sensor, pts, found.score)
            if match is None:
                self.stats.not_verified += 1
                continue
            self.stats.found += 1
            out += self._confirm(match, chain, travel)
        return out

    def _correlative(self, probe: np.ndarray, covered: list) -> list:
        """The branch-and-bound search of each covered candidate (``covered``: submap, start pose, window
        half widths), in their order; on a pool of threads when there are several, as each search only
        reads its own submap's grid."""
        bc = self.bc
        jobs = [(s.search, start, wxy, wth) for s, start, wxy, wth in covered]  # drawn here, in this thread

        def one(job):
            matcher, start, wxy, wth = job
            return matcher.match(probe, start, wxy, wth, bc.loop_min_score,
                                 unique=(bc.loop_unique_ratio, bc.loop_unique_radius),
                                 step_range=bc.search_step_range)

        if len(jobs) < 2 or self._threads < 2:
            return [one(job) for job in jobs]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=self._threads, thread_name_prefix="coopslam-loops")
        return list(self._pool.map(one, jobs))

    def _verify(self, s: Submap, n: int, pose: np.ndarray, sensor: np.ndarray, pts: np.ndarray,
                score: float) -> LoopMatch | None:
        bc = self.bc
        m = s.maps
        r = self.matcher.match(m.tables[0], m.data, m.geom, pose, sensor, pts)
        moved = relative(pose, r.pose)
        if (not r.used_match or np.hypot(moved[0], moved[1]) > 2.0 * bc.search_resolution
                or abs(moved[2]) > VERIFY_THETA):
            return None
        info = self.matcher.information(m.tables[0], m.data, m.geom, r.pose, pts) / bc.match_sigma**2
        info = information_in_pose_frame(info, r.pose[2])
        ev, vec = np.linalg.eigh(info[:2, :2])
        if ev[0] < bc.loop_degenerate_ratio * ev[1]:  # along a corridor: the search's position is a guess
            v = np.r_[vec[:, 0], 0.0]
            keep = np.eye(3) - np.outer(v, v)
            info = keep @ info @ keep
        strongest = float(np.linalg.eigvalsh(info[:2, :2])[-1])
        cap = 1.0 / bc.loop_sigma**2
        if strongest > cap:
            info = info * (cap / strongest)
        return LoopMatch(s.index, s.anchor, n, relative(s.anchor_pose, r.pose), info, float(score))

    def _confirm(self, match: LoopMatch, chain: np.ndarray, travel: np.ndarray) -> list[LoopMatch]:
        """``match`` and the recent matches it agrees with, those not yet confirmed; ``match`` stays
        among the recent ones either way."""
        self._recent = [m for m in self._recent if match.b - m.b <= self.bc.loop_confirm_nodes]
        out = []
        if self._recent:
            agree = self._agree(match, self._recent, chain, travel)
            for other in (m for m, ok in zip(self._recent, agree) if ok):
                if id(other) not in self._confirmed:
                    self._confirmed.add(id(other))
                    out.append(other)
            if agree.any():
                self._confirmed.add(id(match))
                out.append(match)
        self._recent.append(match)
        self._confirmed &= {id(m) for m in self._recent}
        self.stats.confirmed += len(out)
        return out

    @staticmethod
    def _agree(m1: LoopMatch, others: list[LoopMatch], chain: np.ndarray, travel: np.ndarray) -> np.ndarray:
        """For each other match m2: whether the cycle a1 -> a2 (the filter's steps) -> b2 (match 2) -> b1
        (steps) -> a1 (match 1 reversed) closes, within a tolerance growing with the steps' travel."""
        a2 = np.array([m.a for m in others])
        b2 = np.array([m.b for m in others])
        z2 = np.array([m.z for m in others])
        rel_a = relative(chain[m1.a], chain[a2])
        rel_b = relative(chain[b2], chain[m1.b])
        cycle = compose(compose(compose(rel_a, z2), rel_b), inverse(m1.z))
        length = np.abs(travel[a2] - travel[m1.a]) + np.abs(travel[m1.b] - travel[b2])
        return ((np.hypot(cycle[:, 0], cycle[:, 1]) < CONFIRM_XY + CONFIRM_XY_PER_M * length)
                & (np.abs(wrap_angle(cycle[:, 2])) < CONFIRM_THETA + CONFIRM_THETA_PER_M * length))
