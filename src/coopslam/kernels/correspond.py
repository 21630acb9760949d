"""Correspondence search for ICP: the nearest occupied cell means around a point."""

from __future__ import annotations

import numpy as np
from numba import njit

from .grid import tile_id

__all__ = ["nearest_two", "correspondences"]


@njit(cache=True)
def nearest_two(table, data, geom, wx, wy, radius, occ):
    """The two occupied cell means (log-odds > occ) nearest to world point (wx, wy) within a square
    window of ``radius`` cells around its cell. Returns (count, ax, ay, d2a, bx, by, d2b), count in 0..2,
    a the nearest; missing entries are NaN/inf."""
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    msk = (1 << shift) - 1
    ix = int(np.floor((wx - ox) / res))
    iy = int(np.floor((wy - oy) / res))
    d2a = np.inf
    d2b = np.inf
    ax = np.nan
    ay = np.nan
    bx = np.nan
    by = np.nan
    for yy in range(iy - radius, iy + radius + 1):
        for xx in range(ix - radius, ix + radius + 1):
            t = tile_id(table, shift, xx, yy)
            if t < 0:
                continue
            cy = yy & msk
            cx = xx & msk
            if data[t, cy, cx, 0] <= occ:
                continue
            mx = ox + (xx + 0.5) * res + data[t, cy, cx, 1]
            my = oy + (yy + 0.5) * res + data[t, cy, cx, 2]
            d2 = (mx - wx) * (mx - wx) + (my - wy) * (my - wy)
            if d2 < d2a:
                d2b = d2a
                bx = ax
                by = ay
                d2a = d2
                ax = mx
                ay = my
            elif d2 < d2b:
                d2b = d2
                bx = mx
                by = my
    count = 0
    if d2a < np.inf:
        count = 1
    if d2b < np.inf:
        count = 2
    return count, ax, ay, d2a, bx, by, d2b


@njit(cache=True)
def correspondences(table, data, geom, world_pts, radius, occ):
    """``nearest_two`` for every point of float64 (m, 2). Returns count int64 (m,), a float64 (m, 2),
    b float64 (m, 2) (NaN where missing)."""
    m = world_pts.shape[0]
    count = np.zeros(m, np.int64)
    a = np.full((m, 2), np.nan)
    b = np.full((m, 2), np.nan)
    for i in range(m):
        k, ax, ay, _, bx, by, _ = nearest_two(table, data, geom, world_pts[i, 0], world_pts[i, 1], radius, occ)
        count[i] = k
        a[i, 0] = ax
        a[i, 1] = ay
        b[i, 0] = bx
        b[i, 1] = by
    return count, a, b
