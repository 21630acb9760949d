"""Smoothing the filter's trajectory afterwards: a pose graph over its processed scans.

A particle filter only ever corrects the present: when a scan along an aisle finally sees structure
mapped long before (the start area, an end wall), the pose jumps and the aisle behind it keeps the
error it drifted by. Here the processed scans are drawn into submaps of ``submap_nodes`` consecutive
scans at the filter's poses, and the graph has four kinds of constraint (:func:`constraints` builds it,
:data:`KINDS` names them):

- the filter's step between consecutive scans (``step_sigma``: it holds the chain along an aisle,
  where the scans alone say little; the filter had the odometry and the whole map; its standard
  deviations were set from the steps' errors against a simulation's truth, ``bench/smoother_edges.py``);
- each scan matched again with PL-ICP against the submap before its own (it holds the heading and the
  position across an aisle where the filter's step jumped);
- each pose held weakly where the filter put it (``prior_sigma``, None: not held): the filter had the
  whole map, which the submap matches do not, and a chain of them drifts where nothing else holds it;
- each scan against up to ``loop_submaps`` submaps far away in the sequence but near in space, only
  where the match holds the scan in both directions (``loop_min_information``). Along an aisle such
  matches repeat the filter's own error with more noise (docs/RESULTS.md, "why it cannot fix the
  house's scale").

A match ties the scan to its submap's last scan, with PL-ICP's information J^T J / ``match_sigma``^2,
turned from the world frame it is computed in into the edge's (:func:`.graph.information_in_pose_frame`).
Matches that move the scan past ``max_correction_xy`` or ``max_correction_theta`` are dropped. The
least-squares solution (:mod:`.graph`, Huber-robust) spreads each correction over the scans whose
constraints are weak in its direction, as Cartographer's sparse pose adjustment does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..filter.rbpf import select_match_points
from ..mapping.grid import MapSet
from ..matching.base import make_matcher
from ..se2 import relative, wrap_angle
from .graph import Edges, information_in_pose_frame, optimize

__all__ = ["smooth", "constraints", "Constraints", "SmoothReport", "KINDS", "STEP", "LOCAL", "LOOP", "PRIOR"]


@dataclass(frozen=True)
class SmoothReport:
    nodes: int
    submaps: int
    local_edges: int  # filter steps and matches against the previous submap
    loop_edges: int  # accepted
    loop_rejected: int  # matches that failed or moved the scan farther than the gates
    loop_outliers: int  # accepted, then dropped for a large error after solving
    iterations: int
    cost_start: float
    cost_end: float
    max_shift_m: float  # the largest move of a processed pose
    prior_edges: int = 0  # poses held to the filter's (prior_sigma)

    def as_dict(self) -> dict:
        return dict(vars(self))


def _match_points(scan, config: Config) -> tuple[np.ndarray, np.ndarray]:
    """A kept scan's laser origin and the endpoints the filter matched (float64)."""
    sensor, pts, hit = scan
    sensor = np.ascontiguousarray(sensor, dtype=np.float64)
    return sensor, select_match_points(pts, hit, config.matcher)


# the kinds of constraint (Constraints.kind)
STEP, LOCAL, LOOP, PRIOR = 0, 1, 2, 3
KINDS = ("step", "local", "loop", "prior")


@dataclass(frozen=True)
class Constraints:
    """The smoother's graph before solving: its edges, each edge's kind (STEP, LOCAL, LOOP or PRIOR),
    the loop matches turned away, and the number of submaps."""

    edges: Edges
    kind: np.ndarray  # int8 (E,)
    rejected: int
    submaps: int


def smooth(scans: list, poses: np.ndarray, config: Config) -> tuple[np.ndarray, SmoothReport]:
    """The processed scans' poses after smoothing. ``scans``: (sensor, endpoints, hit) in the base frame
    for each processed scan, as the filter inserted them; ``poses`` float64 (n, 3) the filter's (best
    particle's) poses of them. Returns the new poses (n, 3) and a report."""
    sc = config.smoother
    x0 = np.array(poses, dtype=np.float64)
    n = x0.shape[0]
    c = constraints(scans, x0, config)
    if c.submaps < 2:
        return x0, SmoothReport(n, c.submaps, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0)
    edges = c.edges
    is_loop = c.kind == LOOP
    n_prior = int((c.kind == PRIOR).sum())
    n_local = int(((c.kind == STEP) | (c.kind == LOCAL)).sum())
    sol = optimize(x0, edges, iterations=sc.iterations, huber=sc.huber)
    outliers = is_loop & (sol.chi2 > sc.outlier_chi2)
    if outliers.any():  # solve again without the loop constraints the solution disagrees with
        edges = edges.subset(~outliers)
        is_loop = is_loop[~outliers]
        sol = optimize(x0, edges, iterations=sc.iterations, huber=sc.huber)
    shift = float(np.hypot(*(sol.poses[:, :2] - x0[:, :2]).T).max())
    report = SmoothReport(n, c.submaps, n_local, int(is_loop.sum()), c.rejected, int(outliers.sum()),
                          sol.iterations, sol.cost_start, sol.cost_end, shift, n_prior)
    return sol.poses, report


def constraints(scans: list, poses: np.ndarray, config: Config) -> Constraints:
    """The graph :func:`smooth` solves, over the processed scans at ``poses`` (the filter's), as
    ``smooth`` takes them. With fewer than two submaps it has no edges."""
    sc = config.smoother
    mc = config.map
    x0 = np.asarray(poses, dtype=np.float64)
    n = x0.shape[0]
    m = sc.submap_nodes
    n_sub = (n + m - 1) // m
    if n_sub < 2:
        return Constraints(Edges(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)),
                                 np.zeros((0, 3, 3)), np.zeros(0, bool)), np.zeros(0, np.int8), 0, n_sub)
    maps = MapSet(n_sub, mc.resolution, mc.tile_size)
    for k in range(n):
        sensor, pts, hit = scans[k]
        sensor = np.asarray(sensor, dtype=np.float64)
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        maps.prepare(x0[k][None, :], sensor, pts)
        maps.insert(k // m, x0[k], sensor, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max, mc.free_margin)
    # the constraints' matcher: the filter's PL-ICP without its pull towards the prediction or its
    # coarse search (a constraint should say what the scan says)
    matcher = make_matcher(config.matcher.model_copy(update={"prior_weight_xy": 0.0, "prior_weight_theta": 0.0,
                                                             "coarse_refinements": 0}), mc)
    anchor = np.minimum(np.arange(n_sub) * m + m - 1, n - 1)  # a submap's pose: its last scan's
    members = [np.arange(s * m, min((s + 1) * m, n)) for s in range(n_sub)]
    centres = np.array([x0[mem, :2].mean(axis=0) for mem in members])
    w = 1.0 / sc.match_sigma**2  # PL-ICP's information is per unit residual variance
    step_info = np.diag(1.0 / np.asarray(sc.step_sigma) ** 2)
    a_l, b_l, z_l, i_l, kind_l = [], [], [], [], []
    rejected = 0

    def add(a: int, b: int, z: np.ndarray, info: np.ndarray, kind: int) -> None:
        a_l.append(a)
        b_l.append(b)
        z_l.append(z)
        i_l.append(info)
        kind_l.append(kind)

    def match(s: int, k: int, sensor: np.ndarray, pts: np.ndarray):
        """Scan k matched against submap s from its filter pose: the pose and PL-ICP's information there
        (world frame), or None where the match failed or moved the scan past the gates."""
        r = matcher.match(maps.tables[s], maps.data, maps.geom, x0[k], sensor, pts)
        moved = r.pose - x0[k]
        if (not r.used_match or np.hypot(moved[0], moved[1]) > sc.max_correction_xy
                or abs(wrap_angle(moved[2])) > sc.max_correction_theta):
            return None
        return r.pose, matcher.information(maps.tables[s], maps.data, maps.geom, r.pose, pts)

    def add_match(s: int, k: int, pose: np.ndarray, info: np.ndarray, kind: int) -> None:
        """Scan k at ``pose`` in submap s: an edge from the submap's anchor, the information turned
        into the edge's frame and scaled to the residuals' variance."""
        add(int(anchor[s]), k, relative(x0[anchor[s]], pose), w * information_in_pose_frame(info, pose[2]), kind)

    for k in range(1, n):
        s_own = k // m
        sensor, pts = _match_points(scans[k], config)
        # the filter's step from the scan before: it holds the chain along an aisle, where the scans
        # alone say little (the filter had the odometry and the whole map)
        add(k - 1, k, relative(x0[k - 1], x0[k]), step_info, STEP)
        if pts.shape[0] < 3:
            continue
        # and the scan against the submap before its own: it holds the heading and the position across
        # an aisle where the filter's step jumped (a particle that snapped back onto old structure)
        if s_own >= 1:
            s = s_own - 1
            found = match(s, k, sensor, pts)
            if found is not None:
                add_match(s, k, *found, LOCAL)
        if k < m:
            continue
        # loops: submaps whose scans all lie at least min_gap_nodes away in the sequence, near in space
        d = np.hypot(*(centres - x0[k, :2]).T)
        far = [s for s in np.argsort(d) if d[s] <= sc.radius
               and min(abs(int(members[s][0]) - k), abs(int(members[s][-1]) - k)) >= sc.min_gap_nodes]
        for s in far[: sc.loop_submaps]:
            found = match(s, k, sensor, pts)
            if found is None:
                rejected += 1
                continue
            if np.linalg.eigvalsh(found[1][:2, :2])[0] < sc.loop_min_information:
                rejected += 1  # the submap holds the scan in one direction only (along an aisle): no loop
                continue
            add_match(s, k, *found, LOOP)
    if sc.prior_sigma is not None:  # node 0 is held fixed: an edge from it is a prior on the pose
        sxy, st = sc.prior_sigma
        prior_info = np.diag([1.0 / sxy**2, 1.0 / sxy**2, 1.0 / st**2])  # isotropic in xy: any frame
        for k in range(1, n):
            add(0, k, relative(x0[0], x0[k]), prior_info, PRIOR)
    # every constraint is robust (Huber): a filter step can hold a jump, a match a wrong pairing
    edges = Edges(np.asarray(a_l, np.int64), np.asarray(b_l, np.int64), np.asarray(z_l), np.asarray(i_l),
                  np.ones(len(a_l), bool))
    return Constraints(edges, np.asarray(kind_l, np.int8), rejected, n_sub)
