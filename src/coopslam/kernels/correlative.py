"""Correlative scan matching: a brute-force window search over (x, y, theta) on a likelihood grid.

In the spirit of Olson's real-time correlative scan matching: the map's occupied cells are blurred into
a likelihood grid (each cell holds exp(-d^2 / 2 sigma^2) of the distance d to the nearest occupied cell
centre, 0 beyond ``radius`` cells), and every pose of a regular window around a guess is scored by the
mean grid value under the scan's endpoints. The search sees the whole window at once, so it finds a
match that a local method (PL-ICP, hill climbing) started from the guess would miss: a turn on the spot
the guess got wrong by tens of degrees. Translations step by whole cells (the grid's own resolution);
PL-ICP refines the result.

Dense grids here: float64 (H, W), row = y cell, column = x cell, ``origin`` (x, y) the world position of
the lower-left corner of cell (0, 0), ``res`` metres per cell. Plain-NumPy twins are in
:mod:`coopslam.kernels.reference` (``likelihood_grid_dense``, ``correlative_scores_dense``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["likelihood_grid", "correlative_scores", "correlative_search"]


@njit(cache=True, nogil=True)
def likelihood_grid(occupied, radius, sigma):
    """Likelihood grid of a boolean (H, W) occupancy mask: per cell the largest exp(-d^2 / (2 sigma^2))
    over the occupied cells at most ``radius`` cells away in x and in y (d in cells), 0 where none is."""
    h, w = occupied.shape
    out = np.zeros((h, w))
    r = int(radius)
    kern = np.empty((2 * r + 1, 2 * r + 1))
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            kern[dy + r, dx + r] = np.exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma))
    for y in range(h):
        for x in range(w):
            if not occupied[y, x]:
                continue
            for dy in range(-r, r + 1):
                yy = y + dy
                if yy < 0 or yy >= h:
                    continue
                for dx in range(-r, r + 1):
                    xx = x + dx
                    if xx < 0 or xx >= w:
                        continue
                    v = kern[dy + r, dx + r]
                    if v > out[yy, xx]:
                        out[yy, xx] = v
    return out


@njit(cache=True, nogil=True)
def correlative_scores(grid, origin, res, pts, center, half_xy, thetas):
    """Scores of the window around ``center`` (x, y, theta): ``out[t, j, i]`` is the mean grid value under
    the endpoints ``pts`` (float64 (m, 2), base frame) at the pose (center x + (i - half_xy) res,
    center y + (j - half_xy) res, center theta + thetas[t]); endpoints off the grid count 0. An endpoint's
    cell is taken at the rotated pose with the centre's translation, then shifted by whole cells."""
    h, w = grid.shape
    m = pts.shape[0]
    nw = 2 * half_xy + 1
    out = np.zeros((thetas.shape[0], nw, nw))
    if m == 0:
        return out
    for t in range(thetas.shape[0]):
        th = center[2] + thetas[t]
        c, s = np.cos(th), np.sin(th)
        acc = out[t]
        for k in range(m):
            wx = center[0] + c * pts[k, 0] - s * pts[k, 1]
            wy = center[1] + s * pts[k, 0] + c * pts[k, 1]
            cx = int(np.floor((wx - origin[0]) / res)) - half_xy
            cy = int(np.floor((wy - origin[1]) / res)) - half_xy
            for j in range(nw):
                yy = cy + j
                if yy < 0 or yy >= h:
                    continue
                for i in range(nw):
                    xx = cx + i
                    if xx < 0 or xx >= w:
                        continue
                    acc[j, i] += grid[yy, xx]
        for j in range(nw):
            for i in range(nw):
                acc[j, i] /= m
    return out


@njit(cache=True, nogil=True)
def correlative_search(grid, origin, res, pts, center, half_xy, thetas, penalty_xy, penalty_theta):
    """The best pose of the window (see :func:`correlative_scores`): the highest score minus
    ``penalty_xy * (dx^2 + dy^2) + penalty_theta * dtheta^2`` (offsets from ``center``, m and rad), a
    pull towards the guess that decides where the scan fixes little (along a corridor).
    Returns (pose float64 (3,), its score without the penalty, the score at the centre)."""
    sc = correlative_scores(grid, origin, res, pts, center, half_xy, thetas)
    best = -np.inf
    bt, bj, bi = 0, half_xy, half_xy
    for t in range(sc.shape[0]):
        for j in range(sc.shape[1]):
            dy = (j - half_xy) * res
            for i in range(sc.shape[2]):
                dx = (i - half_xy) * res
                v = sc[t, j, i] - penalty_xy * (dx * dx + dy * dy) - penalty_theta * thetas[t] * thetas[t]
                if v > best:
                    best = v
                    bt, bj, bi = t, j, i
    pose = np.empty(3)
    pose[0] = center[0] + (bi - half_xy) * res
    pose[1] = center[1] + (bj - half_xy) * res
    pose[2] = center[2] + thetas[bt]
    # the score at the centre: the theta closest to 0
    t0 = 0
    for t in range(thetas.shape[0]):
        if abs(thetas[t]) < abs(thetas[t0]):
            t0 = t
    return pose, sc[bt, bj, bi], sc[t0, half_xy, half_xy]
