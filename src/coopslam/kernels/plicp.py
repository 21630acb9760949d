"""Point-to-line ICP (Censi's PL-ICP metric) against the map's cell means, and its information.

All work on the tiled grid (layout in :mod:`coopslam.kernels`); ``pts`` are float64 (m, 2) endpoints in
the robot base frame, poses are robot poses (x, y, theta) in the world, and ``prm`` is the matchers'
parameter vector (:mod:`.params`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .correspond import nearest_line, trim_threshold
from .params import Param
from .se2 import wrap_angle

__all__ = ["plicp_match", "plicp_match_from", "plicp_information"]


@njit(cache=True, nogil=True)
def plicp_match(table, data, geom, pose0, pts, prm):
    """PL-ICP from pose0 with the prior at pose0 (see :func:`plicp_match_from`)."""
    return plicp_match_from(table, data, geom, start=pose0, pose0=pose0, pts=pts, prm=prm)


@njit(cache=True, nogil=True)
def _plicp_pairs(table, data, geom, pose, pts, prm, radius, e, ae, jac):
    """One correspondence pass of PL-ICP at ``pose`` with search radius ``radius`` (cells; the window's
    lines at the final radius): each kept point's signed distance to its line into ``e`` (``ae``: its
    absolute value) and its Jacobian row into ``jac``. Returns how many were kept."""
    occ = prm[Param.occ]
    maxd = prm[Param.max_distance]
    res = geom[2]
    ext = prm[Param.line_extension] * res
    npts = int(prm[Param.line_points])
    lwin = int(prm[Param.line_window]) if radius == int(prm[Param.final_radius_cells]) else 0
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def plicp_information(table, data, geom, pose, pts, prm):
    """PL-ICP's information about ``pose`` (a match's result): J^T J over the pairs its last iteration
    uses (final search radius, trimmed) plus the prior's diagonal, in units of one pair's residual
    variance; float64 (3, 3) over (x, y, theta). Fewer pairs than min_correspondences: the prior alone.
    sigma^2 times its inverse is the match's covariance for residuals of standard deviation sigma."""
    m = pts.shape[0]
    e = np.empty(m)
    ae = np.empty(m)
    jac = np.empty((m, 3))
    k = _plicp_pairs(table, data, geom, pose, pts, prm, int(prm[Param.final_radius_cells]), e, ae, jac)
    if k >= prm[Param.min_correspondences]:
        h, _, _, _ = _normal_equations(e, ae, jac, k, trim_threshold(ae, k, prm[Param.trim_fraction]))
    else:
        h = np.zeros((3, 3))
    h[0, 0] += prm[Param.prior_xy]
    h[1, 1] += prm[Param.prior_xy]
    h[2, 2] += prm[Param.prior_theta]
    return h


CYCLE_MAX = 4  # the longest cycle of poses PL-ICP's iterations are checked for


@njit(cache=True, nogil=True)
def _period(back, pose, at_final):
    """The shortest period p (2 .. CYCLE_MAX) with ``pose`` equal, bit for bit, to ``back[p - 1]`` (the
    pose p iterations ago), where the last p iterations all ran at the final radius (``at_final``
    of them did); 0 if none."""
    for p in range(2, CYCLE_MAX + 1):
        if p <= at_final and pose[0] == back[p - 1, 0] and pose[1] == back[p - 1, 1] and pose[2] == back[p - 1, 2]:
            return p
    return 0


@njit(cache=True, nogil=True)
def plicp_match_from(table, data, geom, start, pose0, pts, prm):
    """Point-to-line ICP (Censi's PL-ICP metric on the map's cell means), Gauss-Newton on SE(2).

    Each endpoint is paired with the two nearest occupied cell means (with line_points > 2: the line
    fitted to that many nearest, :func:`~coopslam.kernels.correspond.nearest_line`); the squared
    distance to the line through them is minimized; residuals above max_distance are outliers and the
    worst trim_fraction of the rest is dropped each iteration; with line_window > 0, once the search
    radius is down to final_radius_cells, the window's line of
    :func:`~coopslam.kernels.correspond.nearest_line` (the k nearest's lines capture, the window's
    refine). A weak prior (prior_xy, prior_theta) holds directions the scan does not constrain (a
    featureless corridor) at the predicted pose. The search radius shrinks from
    search_radius_cells to final_radius_cells once a step moves less than half a cell. A point must
    project onto the segment a-b or at most line_extension cells beyond its ends.
    Iterations start at ``start``; the prior holds ``pose0``. Where trimming flips the kept pairs, so
    that the iterations cycle through two to four poses, they stop at the first repeat and return what
    the last of max_iterations would (the same result, fewer iterations).
    Returns (pose, iterations, converged, n_used, rms residual).
    """
    m = pts.shape[0]
    pose = start.copy()
    e = np.empty(m)
    ae = np.empty(m)
    jac = np.empty((m, 3))
    radius = int(prm[Param.search_radius_cells])
    conv = False
    it = 0
    n_used = 0
    rms = np.nan
    r_final = int(prm[Param.final_radius_cells])
    max_it = int(prm[Param.max_iterations])
    # the poses (and their n_used, rms) of the last CYCLE_MAX iterations, newest first, and the first
    # iteration at the final radius: to see a cycle
    back = np.full((CYCLE_MAX, 3), np.nan)
    n_back = np.zeros(CYCLE_MAX, np.int64)
    rms_back = np.full(CYCLE_MAX, np.nan)
    first_final = max_it + 1
    for it in range(1, max_it + 1):
        if radius == r_final and first_final > max_it:
            first_final = it
        k = _plicp_pairs(table, data, geom, pose, pts, prm, radius, e, ae, jac)
        if k < prm[Param.min_correspondences]:
            n_used = k
            break
        h, g, n_used, sse = _normal_equations(e, ae, jac, k, trim_threshold(ae, k, prm[Param.trim_fraction]))
        rms = np.sqrt(sse / max(n_used, 1))
        damp = 1e-9 * (h[0, 0] + h[1, 1] + h[2, 2])  # keeps a degenerate (corridor) system solvable
        h[0, 0] += prm[Param.prior_xy] + damp
        h[1, 1] += prm[Param.prior_xy] + damp
        h[2, 2] += prm[Param.prior_theta] + damp
        g[0] += prm[Param.prior_xy] * (pose[0] - pose0[0])
        g[1] += prm[Param.prior_xy] * (pose[1] - pose0[1])
        g[2] += prm[Param.prior_theta] * wrap_angle(pose[2] - pose0[2])
        delta = -np.linalg.solve(h, g)
        if not (np.isfinite(delta[0]) and np.isfinite(delta[1]) and np.isfinite(delta[2])):
            n_used = 0
            break
        pose[0] += delta[0]
        pose[1] += delta[1]
        pose[2] = wrap_angle(pose[2] + delta[2])
        step = np.sqrt(delta[0] * delta[0] + delta[1] * delta[1])
        if step < prm[Param.epsilon_xy] and abs(delta[2]) < prm[Param.epsilon_theta]:
            if radius == r_final:
                conv = True
                break
        if step < 0.5 * geom[2]:
            radius = r_final
        period = _period(back, pose, it - first_final + 1)
        if period > 0:
            # Back where it was ``period`` iterations ago, every step between at the final radius: the
            # pairs, and so every later step, repeat with that period (the trimmed set cycles) and it
            # would never converge. What the last iteration would have returned is known: stop there.
            r = (max_it - it) % period
            if r > 0:
                pose[:] = back[period - r - 1]
                n_used = n_back[period - r - 1]
                rms = rms_back[period - r - 1]
            it = max_it
            break
        for j in range(CYCLE_MAX - 1, 0, -1):
            back[j] = back[j - 1]
            n_back[j] = n_back[j - 1]
            rms_back[j] = rms_back[j - 1]
        back[0] = pose
        n_back[0] = n_used
        rms_back[0] = rms
    return pose, it, conv, n_used, rms
