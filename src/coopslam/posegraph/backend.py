"""The back end: a pose graph over the filter's processed scans that closes the loops the filter missed.

A particle filter closes a loop only where a particle that is already right survives to the revisit.
Here each processed scan becomes a node, tied to the one before by the filter's step (the best
particle's trajectory, read again at every solution, so the steps follow the lineage the filter
settles on). Every ``submap_nodes`` nodes form a submap (:mod:`.submaps`). Each new node is searched
in the earlier submaps near its estimate (:mod:`.loops`), and once new loop matches are in, the graph
is solved every ``optimize_every`` nodes, and not before it has grown by ``optimize_growth`` since the
last solution (:mod:`.graph`): later searches start from the corrected
estimates, and :meth:`Backend.correct` gives the corrected pose of the current scan. At the end the
graph is solved once more over the filter's final trajectory, from it, with every loop found.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..se2 import compose, relative
from .graph import Edges, optimize
from .loops import LoopMatch, LoopSearch
from .submaps import Submap, draw_submap

__all__ = ["Backend", "BackendResult"]


@dataclass
class BackendResult:
    poses: np.ndarray  # the nodes' poses, float64 (n, 3)
    loops: list[LoopMatch]  # the loop edges the final solution kept
    report: dict = field(default_factory=dict)


class Backend:
    """The pose graph of one run (module docstring). Feed it each processed scan with
    :meth:`add_node`; :meth:`finish` solves it over the filter's final trajectory."""

    def __init__(self, config: Config):
        self.config = config
        self.bc = config.backend
        self.scans: list[tuple] = []  # (sensor, endpoints float32, hit) per node, base frame
        self.chain = np.zeros((0, 3))  # the best particle's poses of the nodes, as last given
        self.submaps: list[Submap] = []
        self.loops: list[LoopMatch] = []  # confirmed loop matches
        self.search = LoopSearch(config)
        self.solution = np.zeros((0, 3))  # the last solution, of nodes 0 .. len - 1
        self._pending = 0  # confirmed loops not yet in a solution
        self._travel = np.zeros(0)  # cumulative travel along the chain, per node
        self.solves = 0
        self.seconds = {"submaps": 0.0, "search": 0.0, "solve": 0.0}

    @property
    def nodes(self) -> int:
        return len(self.scans)

    def add_node(self, scan: tuple, chain: np.ndarray) -> None:
        """The next processed scan (``scan``: sensor, endpoints, hit in the base frame) and the best
        particle's poses of every node so far, this one last (float64 (n + 1, 3))."""
        self.scans.append(scan)
        self._set_chain(chain)
        n = self.nodes - 1
        m = self.bc.submap_nodes
        if (n + 1) % m == 0:
            t0 = time.perf_counter()
            self._draw_submap(np.arange(n + 1 - m, n + 1))
            self.seconds["submaps"] += time.perf_counter() - t0
        estimates = self._initial()  # the search and a solution start from the same estimates
        if self.submaps:
            t0 = time.perf_counter()
            found = self.search.search(n, scan, estimates, self.submaps, self.chain, self._travel)
            self.seconds["search"] += time.perf_counter() - t0
            self.loops += found
            self._pending += len(found)
        since = n + 1 - len(self.solution)
        if self._pending and since >= max(self.bc.optimize_every, self.bc.optimize_growth * len(self.solution)):
            # while mapping, a quicker solution: it only guides the next searches and the live pose
            self.solution = self._solve(estimates, quick=True).poses
            self._pending = 0

    def estimate(self, k: int) -> np.ndarray:
        """Node k's pose now: the last solution's, or for a node after it the solution's last node
        carried on by the filter's steps."""
        last = len(self.solution) - 1
        if k <= last:
            return self.solution[k]
        if last < 0:
            return self.chain[k]
        return compose(self.solution[last], relative(self.chain[last], self.chain[k]))

    def correct(self, pose: np.ndarray) -> np.ndarray:
        """A pose in the frame of the filter's current trajectory, moved by the correction of its last node."""
        last = self.nodes - 1
        if last < 0 or len(self.solution) == 0:
            return np.asarray(pose, dtype=np.float64)
        return compose(self.estimate(last), relative(self.chain[last], pose))

    def finish(self, chain: np.ndarray) -> BackendResult:
        """The graph solved over the filter's final trajectory ``chain`` (n, 3), started from it."""
        self._set_chain(chain)
        t0 = time.perf_counter()
        sol = self._solve(self.chain)
        kept = [lp for lp, inlier in zip(self.loops, sol.inliers[self.nodes - 1:]) if inlier]
        shift = np.hypot(*(sol.poses[:, :2] - self.chain[:, :2]).T)
        report = {
            "nodes": self.nodes,
            "submaps": len(self.submaps),
            "submaps_drawn": self.search.views.drawn,
            "loops": {**self.search.stats.as_dict(), "in_graph": len(self.loops), "kept": len(kept)},
            "solves_while_mapping": self.solves - 1,
            "largest_correction_m": float(shift.max()) if shift.size else 0.0,
            "seconds": {**self.seconds, "final_solve": time.perf_counter() - t0},
        }
        return BackendResult(sol.poses, kept, report)

    # -- the graph -------------------------------------------------------------------------------
    def _set_chain(self, chain: np.ndarray) -> None:
        self.chain = np.array(chain, dtype=np.float64).reshape(-1, 3)
        steps = np.hypot(*np.diff(self.chain[:, :2], axis=0).T)
        self._travel = np.r_[0.0, np.cumsum(steps)]

    def _draw_submap(self, nodes: np.ndarray) -> None:
        bc = self.bc
        self.submaps.append(draw_submap(len(self.submaps), nodes, [self.scans[k] for k in nodes], self.chain[nodes],
                                        self.config.map, bc.search_resolution, bc.search_sigma, bc.search_radius,
                                        bc.search_depth, self.search.views))

    def _edges(self) -> Edges:
        """The filter's steps (from the chain) and every confirmed loop."""
        c = self.chain
        k = len(c)
        step_info = np.diag(1.0 / np.asarray(self.bc.step_sigma) ** 2)
        steps = Edges(np.arange(k - 1), np.arange(1, k), relative(c[:-1], c[1:]).reshape(-1, 3),
                      np.repeat(step_info[None], k - 1, axis=0), np.zeros(k - 1, bool))
        loops = [lp for lp in self.loops if lp.b < k]
        if not loops:
            return steps
        return Edges.concat([steps, Edges(np.array([lp.a for lp in loops], np.int64),
                                          np.array([lp.b for lp in loops], np.int64),
                                          np.array([lp.z for lp in loops]), np.array([lp.info for lp in loops]),
                                          np.ones(len(loops), bool))])

    def _initial(self) -> np.ndarray:
        """Every node's estimate (:meth:`estimate`), at once."""
        last = len(self.solution) - 1
        if last < 0:
            return self.chain.copy()
        later = compose(self.solution[last], relative(self.chain[last], self.chain[last + 1:]))
        return np.vstack((self.solution, later.reshape(-1, 3)))

    def _solve(self, start: np.ndarray, quick: bool = False):
        t0 = time.perf_counter()
        steps = {"iterations": 3, "graduation": 2.0, "graduation_steps": 12} if quick else {"iterations": self.bc.iterations}
        sol = optimize(start, self._edges(), robust_chi2=self.bc.robust_chi2, **steps)
        self.seconds["solve"] += time.perf_counter() - t0
        self.solves += 1
        return sol


def warm_up(config: Config) -> None:
    """Compile (or load from numba's cache) the kernels the back end runs, on a tiny made-up submap."""
    from ..mapping.render import draw_scans
    from .relocate import relocate

    a = np.linspace(-np.pi, np.pi, 64, endpoint=False)
    pts = np.column_stack((2 * np.cos(a), 2 * np.sin(a)))
    scan = (np.zeros(2), pts.astype(np.float32), np.ones(len(pts), bool))
    poses = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    bc = config.backend
    s = draw_submap(0, np.arange(2), [scan, scan], poses, config.map, bc.search_resolution, bc.search_sigma,
                    bc.search_radius, bc.search_depth)
    if s.search is not None:
        s.search.match(pts[::4], poses[1], 0.3, 0.05, 0.0, unique=(bc.loop_unique_ratio, bc.loop_unique_radius))
    optimize(poses, Edges(np.zeros(1, np.int64), np.ones(1, np.int64), poses[1:], np.eye(3)[None], np.ones(1, bool)))
    relocate(poses, [(np.zeros(2), pts.astype(np.float32))] * 2, draw_scans([scan], poses[:1], config.map), config)
