"""Scan-to-map registration loops: point-to-line ICP, point-to-point ICP, GMapping's hill climbing,
and a batch over particles (parallel: each particle reads only its own map).

All work on the tiled grid (layout in :mod:`coopslam.kernels`); ``pts`` are float64 (m, 2) endpoints in
the robot base frame and poses are robot poses (x, y, theta) in the world.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .correspond import nearest_line, nearest_two
from .scoring import score_scan

__all__ = ["plicp_match", "plicp_information", "icp_match", "hillclimb_match", "match_all", "PARAMS", "KIND_CODES"]

KIND_CODES = {"hillclimb": 0, "icp": 1, "plicp": 2}
# Order of the float64 parameter vector passed to the kernels.
PARAMS = (
    "occ", "max_iterations", "search_radius_cells", "final_radius_cells", "max_distance", "trim_fraction",
    "epsilon_xy", "epsilon_theta", "min_correspondences", "prior_xy", "prior_theta",
    "kernel", "score_sigma", "likelihood_sigma", "null_likelihood", "step",
    "linear_step", "angular_step", "refinements", "minimum_score", "coarse_refinements", "coarse_max_shift",
    "line_extension", "line_points", "line_window",
)
P = {name: i for i, name in enumerate(PARAMS)}
_OCC, _MAXIT, _R0, _R1, _MAXD, _TRIM, _EXY, _ET, _MINC, _PXY, _PT = range(11)
_KER, _SS, _LS, _NL, _STEP, _LSTEP, _ASTEP, _REF, _MINS, _COARSE, _CMAX, _EXT, _LPTS, _LWIN = range(11, 25)


@njit(cache=True)
def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def _trim_threshold(err, n, trim):
    """|error| at or below which the best (1 - trim) of the first n entries lie."""
    if trim <= 0.0 or n == 0:
        return np.inf
    srt = np.sort(err[:n])
    keep = max(1, int(np.ceil((1.0 - trim) * n)))
    return srt[keep - 1]


@njit(cache=True)
def plicp_match(table, data, geom, pose0, pts, prm):
    """PL-ICP from pose0 with the prior at pose0 (see :func:`plicp_match_from`)."""
    return plicp_match_from(table, data, geom, start=pose0, pose0=pose0, pts=pts, prm=prm)


@njit(cache=True)
def _plicp_pairs(table, data, geom, pose, pts, prm, radius, e, ae, jac):
    """One correspondence pass of PL-ICP at ``pose`` with search radius ``radius`` (cells; the window's
    lines at the final radius): each kept point's signed distance to its line into ``e`` (``ae``: its
    absolute value) and its Jacobian row into ``jac``. Returns how many were kept."""
    occ = prm[_OCC]
    maxd = prm[_MAXD]
    res = geom[2]
    ext = prm[_EXT] * res
    npts = int(prm[_LPTS])
    lwin = int(prm[_LWIN]) if radius == int(prm[_R1]) else 0
    c, s = np.cos(pose[2]), np.sin(pose[2])
    k = 0
    for i in range(pts.shape[0]):
        px = pts[i, 0]
        py = pts[i, 1]
        wx = pose[0] + c * px - s * py
        wy = pose[1] + s * px + c * py
        cnt, ax, ay, d2a, bx, by, d2b = nearest_line(table, data, geom, wx, wy, radius, occ, npts, lwin)
        if cnt < 2 or d2a > maxd * maxd * 4.0:
            continue
        ux = bx - ax
        uy = by - ay
        un = np.sqrt(ux * ux + uy * uy)
        if un < 0.2 * res:
            continue
        nx = -uy / un
        ny = ux / un
        r = nx * (wx - ax) + ny * (wy - ay)
        if abs(r) > maxd:
            continue
        if abs(ny * (wx - ax) - nx * (wy - ay) - 0.5 * un) > 0.5 * un + ext:
            continue  # beyond the end of the mapped surface: the line is extrapolated
        e[k] = r
        ae[k] = abs(r)
        jac[k, 0] = nx
        jac[k, 1] = ny
        jac[k, 2] = nx * (-s * px - c * py) + ny * (c * px - s * py)
        k += 1
    return k


@njit(cache=True)
def _normal_equations(e, ae, jac, k, thr):
    """Gauss-Newton's J^T J and J^T e over the first ``k`` pairs whose |residual| is at most ``thr``;
    returns (h, g, n_used, sum of squared residuals)."""
    h = np.zeros((3, 3))
    g = np.zeros(3)
    n_used = 0
    sse = 0.0
    for i in range(k):
        if ae[i] > thr:
            continue
        n_used += 1
        sse += e[i] * e[i]
        for a in range(3):
            g[a] += jac[i, a] * e[i]
            for b in range(3):
                h[a, b] += jac[i, a] * jac[i, b]
    return h, g, n_used, sse


@njit(cache=True)
def plicp_information(table, data, geom, pose, pts, prm):
    """PL-ICP's information about ``pose`` (a match's result): J^T J over the pairs its last iteration
    uses (final search radius, trimmed) plus the prior's diagonal, in units of one pair's residual
    variance; float64 (3, 3) over (x, y, theta). Fewer pairs than min_correspondences: the prior alone.
    sigma^2 times its inverse is the match's covariance for residuals of standard deviation sigma."""
    m = pts.shape[0]
    e = np.empty(m)
    ae = np.empty(m)
    jac = np.empty((m, 3))
    k = _plicp_pairs(table, data, geom, pose, pts, prm, int(prm[_R1]), e, ae, jac)
    if k >= prm[_MINC]:
        h, _, _, _ = _normal_equations(e, ae, jac, k, _trim_threshold(ae, k, prm[_TRIM]))
    else:
        h = np.zeros((3, 3))
    h[0, 0] += prm[_PXY]
    h[1, 1] += prm[_PXY]
    h[2, 2] += prm[_PT]
    return h


@njit(cache=True)
def plicp_match_from(table, data, geom, start, pose0, pts, prm):
    """Point-to-line ICP (Censi's PL-ICP metric on the map's cell means), Gauss-Newton on SE(2).

    Each endpoint is paired with the two nearest occupied cell means (with line_points > 2: the line
    fitted to that many nearest, :func:`~coopslam.kernels.correspond.nearest_line`); the squared
    distance to the line through them is minimized; residuals above max_distance are outliers and the worst trim_fraction of
    the rest is dropped each iteration; with line_window > 0, once the search radius is down to
    final_radius_cells, the window's line of :func:`~coopslam.kernels.correspond.nearest_line` (the
    k nearest's lines capture, the window's refine). A weak prior (prior_xy, prior_theta) holds directions the scan
    does not constrain (a featureless corridor) at the predicted pose. The search radius shrinks from
    search_radius_cells to final_radius_cells once a step moves less than half a cell. A point must
    project onto the segment a-b or at most line_extension cells beyond its ends.
    Iterations start at ``start``; the prior holds ``pose0``.
    Returns (pose, iterations, converged, n_used, rms residual).
    """
    m = pts.shape[0]
    pose = start.copy()
    e = np.empty(m)
    ae = np.empty(m)
    jac = np.empty((m, 3))
    radius = int(prm[_R0])
    conv = False
    it = 0
    n_used = 0
    rms = np.nan
    r_final = int(prm[_R1])
    for it in range(1, int(prm[_MAXIT]) + 1):
        k = _plicp_pairs(table, data, geom, pose, pts, prm, radius, e, ae, jac)
        if k < prm[_MINC]:
            n_used = k
            break
        h, g, n_used, sse = _normal_equations(e, ae, jac, k, _trim_threshold(ae, k, prm[_TRIM]))
        rms = np.sqrt(sse / max(n_used, 1))
        damp = 1e-9 * (h[0, 0] + h[1, 1] + h[2, 2])  # keeps a degenerate (corridor) system solvable
        h[0, 0] += prm[_PXY] + damp
        h[1, 1] += prm[_PXY] + damp
        h[2, 2] += prm[_PT] + damp
        g[0] += prm[_PXY] * (pose[0] - pose0[0])
        g[1] += prm[_PXY] * (pose[1] - pose0[1])
        g[2] += prm[_PT] * _wrap(pose[2] - pose0[2])
        delta = -np.linalg.solve(h, g)
        if not (np.isfinite(delta[0]) and np.isfinite(delta[1]) and np.isfinite(delta[2])):
            n_used = 0
            break
        pose[0] += delta[0]
        pose[1] += delta[1]
        pose[2] = _wrap(pose[2] + delta[2])
        step = np.sqrt(delta[0] * delta[0] + delta[1] * delta[1])
        if step < prm[_EXY] and abs(delta[2]) < prm[_ET]:
            if radius == r_final:
                conv = True
                break
        if step < 0.5 * geom[2]:
            radius = r_final
    return pose, it, conv, n_used, rms


@njit(cache=True)
def icp_match(table, data, geom, pose0, pts, prm):
    """Point-to-point ICP against the map's cell means: nearest mean per endpoint, closed-form SE(2)
    alignment (centroids + one rotation angle), same outlier rules and radius schedule as plicp_match.
    Returns (pose, iterations, converged, n_used, rms residual)."""
    occ = prm[_OCC]
    maxd = prm[_MAXD]
    res = geom[2]
    m = pts.shape[0]
    pose = pose0.copy()
    q = np.empty((m, 2))
    a = np.empty((m, 2))
    ae = np.empty(m)
    radius = int(prm[_R0])
    conv = False
    it = 0
    n_used = 0
    rms = np.nan
    for it in range(1, int(prm[_MAXIT]) + 1):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        k = 0
        for i in range(m):
            wx = pose[0] + c * pts[i, 0] - s * pts[i, 1]
            wy = pose[1] + s * pts[i, 0] + c * pts[i, 1]
            cnt, ax, ay, d2a, _, _, _ = nearest_two(table, data, geom, wx, wy, radius, occ)
            if cnt < 1 or d2a > maxd * maxd:
                continue
            q[k, 0] = wx
            q[k, 1] = wy
            a[k, 0] = ax
            a[k, 1] = ay
            ae[k] = np.sqrt(d2a)
            k += 1
        if k < prm[_MINC]:
            n_used = k
            break
        thr = _trim_threshold(ae, k, prm[_TRIM])
        qx = 0.0
        qy = 0.0
        mx = 0.0
        my = 0.0
        n_used = 0
        sse = 0.0
        for i in range(k):
            if ae[i] <= thr:
                qx += q[i, 0]
                qy += q[i, 1]
                mx += a[i, 0]
                my += a[i, 1]
                sse += ae[i] * ae[i]
                n_used += 1
        qx /= n_used
        qy /= n_used
        mx /= n_used
        my /= n_used
        rms = np.sqrt(sse / n_used)
        sxx = 0.0
        sxy = 0.0
        for i in range(k):
            if ae[i] <= thr:
                dqx = q[i, 0] - qx
                dqy = q[i, 1] - qy
                dax = a[i, 0] - mx
                day = a[i, 1] - my
                sxx += dqx * dax + dqy * day
                sxy += dqx * day - dqy * dax
        dth = np.arctan2(sxy, sxx)
        cd, sd = np.cos(dth), np.sin(dth)
        tx = mx - (cd * qx - sd * qy)
        ty = my - (sd * qx + cd * qy)
        nx = cd * pose[0] - sd * pose[1] + tx
        ny = sd * pose[0] + cd * pose[1] + ty
        step = np.sqrt((nx - pose[0]) ** 2 + (ny - pose[1]) ** 2)
        pose[0] = nx
        pose[1] = ny
        pose[2] = _wrap(pose[2] + dth)
        if step < prm[_EXY] and abs(dth) < prm[_ET]:
            if radius == int(prm[_R1]):
                conv = True
                break
        if step < 0.5 * res:
            radius = int(prm[_R1])
    return pose, it, conv, n_used, rms


@njit(cache=True)
def _scored(table, data, geom, pose, sensor, pts, prm):
    """score_scan with the parameter vector's settings: (score, loglik, n_matched)."""
    return score_scan(table, data, geom, pose, sensor, pts, int(prm[_KER]), prm[_OCC], prm[_SS], prm[_LS],
                      prm[_NL], int(prm[_STEP]))


@njit(cache=True)
def _score(table, data, geom, pose, sensor, pts, prm):
    sc, _, _ = _scored(table, data, geom, pose, sensor, pts, prm)
    return sc


@njit(cache=True)
def hillclimb_match(table, data, geom, pose0, sensor, pts, prm, refinements=-1):
    """GMapping's ``ScanMatcher::optimize``: from the pose, try the six moves (+-x, +-y, +-theta) of the
    current step, go to the best if it scores higher, else halve the steps; stop after ``refinements``
    halvings without gain (``refinements`` < 0: the parameter vector's). Returns (pose, evaluations,
    converged, 0, best score)."""
    cur = pose0.copy()
    cur_score = _score(table, data, geom, cur, sensor, pts, prm)
    ldelta = prm[_LSTEP]
    adelta = prm[_ASTEP]
    refinement = 0
    best_score = -1.0
    evals = 1
    trial = np.empty(3)
    while True:
        if best_score >= cur_score:
            refinement += 1
            ldelta *= 0.5
            adelta *= 0.5
        best_score = cur_score
        best_local = cur.copy()
        for move in range(6):
            trial[0] = cur[0]
            trial[1] = cur[1]
            trial[2] = cur[2]
            if move == 0:
                trial[0] += ldelta
            elif move == 1:
                trial[0] -= ldelta
            elif move == 2:
                trial[1] -= ldelta
            elif move == 3:
                trial[1] += ldelta
            elif move == 4:
                trial[2] += adelta
            else:
                trial[2] -= adelta
            sc = _score(table, data, geom, trial, sensor, pts, prm)
            evals += 1
            if sc > cur_score:
                cur_score = sc
                best_local[:] = trial
        cur[:] = best_local
        if not (cur_score > best_score or refinement < (prm[_REF] if refinements < 0 else refinements)):
            break
    cur[2] = _wrap(cur[2])
    return cur, evals, True, 0, best_score


@njit(cache=True)
def match_one(kind, table, data, geom, pose0, sensor, pts, prm, prior=None):
    """Match one scan with the matcher ``kind`` (KIND_CODES), then score it at the result.
    Falls back to pose0 when the matcher found too little to hold on to. For plicp, ``coarse_refinements``
    > 0 first runs GMapping's hill climbing (that many step halvings) and starts PL-ICP from its result,
    at most ``coarse_max_shift`` from pose0: a wider capture range. The PL-ICP prior stays at ``prior``
    (default pose0: e.g. the noise-free odometry prediction of a sampled pose0).
    Returns (pose, iterations, converged, used_match, score, loglik, n_matched)."""
    if kind == 0:
        pose, it, conv, _, sc = hillclimb_match(table, data, geom, pose0, sensor, pts, prm)
        ok = sc > prm[_MINS]
    elif kind == 1:
        pose, it, conv, n, _ = icp_match(table, data, geom, pose0, pts, prm)
        ok = n >= prm[_MINC]
    else:
        start = pose0
        if prm[_COARSE] > 0:  # a coarse likelihood search first widens the capture range of PL-ICP
            start, _, _, _, _ = hillclimb_match(table, data, geom, pose0, sensor, pts, prm, int(prm[_COARSE]))
            dx = start[0] - pose0[0]
            dy = start[1] - pose0[1]
            d = np.sqrt(dx * dx + dy * dy)
            if d > prm[_CMAX]:  # the coarse search must not slide far along a featureless aisle
                start = start.copy()
                start[0] = pose0[0] + dx * prm[_CMAX] / d
                start[1] = pose0[1] + dy * prm[_CMAX] / d
        anchor = pose0 if prior is None else prior
        pose, it, conv, n, _ = plicp_match_from(table, data, geom, start, anchor, pts, prm)
        ok = n >= prm[_MINC]
    if not ok:
        pose = pose0.copy()
    sc, ll, nm = _scored(table, data, geom, pose, sensor, pts, prm)
    return pose, it, conv, ok, sc, ll, nm


@njit(cache=True, parallel=True)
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
