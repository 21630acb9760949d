"""The matchers behind one entry point, and a batch over particles (parallel: each particle reads only its
own map).

All work on the tiled grid (layout in :mod:`coopslam.kernels`); ``pts`` are float64 (m, 2) endpoints in
the robot base frame, poses are robot poses (x, y, theta) in the world, and ``prm`` is the matchers'
parameter vector (:mod:`.params`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .hillclimb import hillclimb_match
from .icp import icp_match
from .params import Param
from .plicp import plicp_match_from
from .scoring import score_with_params

__all__ = ["KIND_CODES", "coarse_start", "match_one", "match_all", "match_scans"]

KIND_CODES = {"hillclimb": 0, "icp": 1, "plicp": 2}


@njit(cache=True, nogil=True)
def coarse_start(table, data, geom, pose0, sensor, pts, prm):
    """Where PL-ICP starts: pose0, or with ``coarse_refinements`` > 0 the result of GMapping's hill
    climbing from it (that many step halvings), a wider capture range than PL-ICP's own, moved back to
    at most ``coarse_max_shift`` from pose0: the climb must not slide far along a featureless aisle."""
    if prm[Param.coarse_refinements] <= 0:
        return pose0
    start, _, _, _, _ = hillclimb_match(table, data, geom, pose0, sensor, pts, prm, int(prm[Param.coarse_refinements]))
    dx = start[0] - pose0[0]
    dy = start[1] - pose0[1]
    d = np.sqrt(dx * dx + dy * dy)
    if d > prm[Param.coarse_max_shift]:
        start = start.copy()
        start[0] = pose0[0] + dx * prm[Param.coarse_max_shift] / d
        start[1] = pose0[1] + dy * prm[Param.coarse_max_shift] / d
    return start


@njit(cache=True, nogil=True)
def _matched_pose(kind, table, data, geom, pose0, sensor, pts, prm, prior):
    """The pose the matcher ``kind`` finds from pose0 (see :func:`match_one`); returns (pose,
    iterations, converged, used_match)."""
    if kind == 0:
        pose, it, conv, _, sc = hillclimb_match(table, data, geom, pose0, sensor, pts, prm)
        ok = sc > prm[Param.minimum_score]
    elif kind == 1:
        pose, it, conv, n, _ = icp_match(table, data, geom, pose0, pts, prm)
        ok = n >= prm[Param.min_correspondences]
    else:
        start = coarse_start(table, data, geom, pose0, sensor, pts, prm)
        anchor = pose0 if prior is None else prior
        pose, it, conv, n, _ = plicp_match_from(table, data, geom, start, anchor, pts, prm)
        ok = n >= prm[Param.min_correspondences]
    if not ok:
        pose = pose0.copy()
    return pose, it, conv, ok


@njit(cache=True, nogil=True)
def match_one(kind, table, data, geom, pose0, sensor, pts, prm, prior=None):
    """Match one scan with the matcher ``kind`` (KIND_CODES), then score it at the result.
    Falls back to pose0 when the matcher found too little to hold on to. PL-ICP starts from
    :func:`coarse_start`, and its prior holds ``prior`` (default pose0: e.g. the noise-free odometry
    prediction of a sampled pose0).
    Returns (pose, iterations, converged, used_match, score, loglik, n_matched)."""
    pose, it, conv, ok = _matched_pose(kind, table, data, geom, pose0, sensor, pts, prm, prior)
    sc, ll, nm = score_with_params(table, data, geom, pose, sensor, pts, prm)
    return pose, it, conv, ok, sc, ll, nm


@njit(cache=True, nogil=True, parallel=True)
def match_all(kind, tables, data, geom, poses, sensor, pts, prm, priors):
    """``match_one`` for every particle k: its map ``tables[k]``, its predicted pose ``poses[k]``, the
    prior ``priors[k]`` (float64 (N, 3)).
    Returns poses float64 (N, 3), iterations int64 (N,), converged bool (N,), used_match bool (N,),
    score, loglik float64 (N,), n_matched int64 (N,)."""
    n = poses.shape[0]
    out = np.empty((n, 3))
    iters = np.zeros(n, np.int64)
    conv = np.zeros(n, np.bool_)
    used = np.zeros(n, np.bool_)
    score = np.zeros(n)
    loglik = np.zeros(n)
    nmatch = np.zeros(n, np.int64)
    for k in prange(n):
        p, it, cv, ok, sc, ll, nm = match_one(kind, tables[k], data, geom, poses[k], sensor, pts, prm, priors[k])
        out[k, 0] = p[0]
        out[k, 1] = p[1]
        out[k, 2] = p[2]
        iters[k] = it
        conv[k] = cv
        used[k] = ok
        score[k] = sc
        loglik[k] = ll
        nmatch[k] = nm
    return out, iters, conv, used, score, loglik, nmatch


@njit(cache=True, nogil=True, parallel=True)
def match_scans(kind, table, data, geom, poses, sensors, pts, starts, prm):
    """``match_one``'s pose for many scans in one map (parallel over the scans; not scored): scan i has
    the endpoints ``pts[starts[i]:starts[i + 1]]`` (float64 (total, 2); ``starts`` int64 (n + 1,)), its laser at
    ``sensors[i]`` (float64 (n, 2)) and starts from ``poses[i]`` (float64 (n, 3)), the prior there.
    Returns poses float64 (n, 3) and used_match bool (n,)."""
    n = poses.shape[0]
    out = np.empty((n, 3))
    used = np.zeros(n, np.bool_)
    for i in prange(n):
        p, _, _, ok = _matched_pose(kind, table, data, geom, poses[i], sensors[i], pts[starts[i]:starts[i + 1]],
                                    prm, poses[i])
        out[i, 0] = p[0]
        out[i, 1] = p[1]
        out[i, 2] = p[2]
        used[i] = ok
    return out, used
