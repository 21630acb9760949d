"""Correspondence search for ICP: the nearest occupied cell means around a point."""

from __future__ import annotations

import numpy as np
from numba import njit

from .grid import tile_id

__all__ = ["nearest_two", "nearest_line", "correspondences", "ELONGATION"]

# a fitted line needs its points spread along it: across-variance at most this fraction of the along-variance
ELONGATION = 0.25


@njit(cache=True, inline="always")
def _window_centre(geom, wx, wy):
    """Map geometry unpacked (ox, oy, res, shift, tile mask) and the cell (ix, iy) of world point (wx, wy):
    the centre of the search window of :func:`nearest_two` and :func:`nearest_line`."""
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    return ox, oy, res, shift, (1 << shift) - 1, int(np.floor((wx - ox) / res)), int(np.floor((wy - oy) / res))


@njit(cache=True, inline="always")
def _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, wx, wy):
    """(True, mean x, mean y, squared distance to (wx, wy)) of cell (xx, yy) if its log-odds exceed
    ``occ``; (False, 0, 0, inf) otherwise."""
    t = tile_id(table, shift, xx, yy)
    if t < 0:
        return False, 0.0, 0.0, np.inf
    cy = yy & msk
    cx = xx & msk
    if data[t, cy, cx, 0] <= occ:
        return False, 0.0, 0.0, np.inf
    mx = ox + (xx + 0.5) * res + data[t, cy, cx, 1]
    my = oy + (yy + 0.5) * res + data[t, cy, cx, 2]
    return True, mx, my, (mx - wx) * (mx - wx) + (my - wy) * (my - wy)


@njit(cache=True)
def nearest_two(table, data, geom, wx, wy, radius, occ):
    """The two occupied cell means (log-odds > occ) nearest to world point (wx, wy) within a square
    window of ``radius`` cells around its cell. Returns (count, ax, ay, d2a, bx, by, d2b), count in 0..2,
    a the nearest; missing entries are NaN/inf."""
    ox, oy, res, shift, msk, ix, iy = _window_centre(geom, wx, wy)
    d2a = np.inf
    d2b = np.inf
    ax = np.nan
    ay = np.nan
    bx = np.nan
    by = np.nan
    for yy in range(iy - radius, iy + radius + 1):
        for xx in range(ix - radius, ix + radius + 1):
            found, mx, my, d2 = _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, wx, wy)
            if not found:
                continue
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


@njit(cache=True, inline="always")
def _hit_count(table, data, shift, msk, xx, yy, occ):
    """Hits of cell (xx, yy) if its log-odds exceed ``occ``, else 0."""
    t = tile_id(table, shift, xx, yy)
    if t < 0:
        return 0.0
    cy = yy & msk
    cx = xx & msk
    if data[t, cy, cx, 0] <= occ:
        return 0.0
    return data[t, cy, cx, 3]


@njit(cache=True)
def nearest_line(table, data, geom, wx, wy, radius, occ, k, window=0):
    """The line through the ``k`` occupied cell means nearest to (wx, wy) (window as in
    :func:`nearest_two`), as the segment a-b that spans their projections onto it: the total-least-squares
    line, so that on a surface two cells thick (a wire-mesh face hit at two depths) the line runs along
    the surface, where the two nearest means alone may lie across it. ``k`` <= 2 is :func:`nearest_two`.
    Returns (count, ax, ay, d2a, bx, by, d2b) like :func:`nearest_two`, d2a the squared distance to the
    nearest mean. Where the k means do not lie along a line (across-variance above ELONGATION times the
    along-variance: a corner, a blob) it returns the two nearest, count 2, as :func:`nearest_two` does.
    With ``window`` > 0 the line is fitted instead to every occupied mean within ``window`` cells of the
    nearest one, weighted by its hits (:func:`_window_line`)."""
    if k <= 2:
        return nearest_two(table, data, geom, wx, wy, radius, occ)
    ox, oy, res, shift, msk, ix, iy = _window_centre(geom, wx, wy)
    nix = ix
    niy = iy
    bd = np.full(k, np.inf)
    bxs = np.zeros(k)
    bys = np.zeros(k)
    for yy in range(iy - radius, iy + radius + 1):
        for xx in range(ix - radius, ix + radius + 1):
            found, mx, my, d2 = _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, wx, wy)
            if not found:
                continue
            if d2 >= bd[k - 1]:
                continue
            j = k - 1
            while j > 0 and d2 < bd[j - 1]:  # insertion keeps the earlier of equal distances first
                bd[j] = bd[j - 1]
                bxs[j] = bxs[j - 1]
                bys[j] = bys[j - 1]
                j -= 1
            bd[j] = d2
            bxs[j] = mx
            bys[j] = my
            if j == 0:
                nix = xx
                niy = yy
    if window > 0 and bd[0] < np.inf:
        return _window_line(table, data, geom, nix, niy, window, occ, bxs[0], bys[0], bd[0], bxs, bys, bd)
    n = 0
    for j in range(k):
        if bd[j] < np.inf:
            n += 1
    if n == 0:
        return 0, np.nan, np.nan, np.inf, np.nan, np.nan, np.inf
    if n == 1:
        return 1, bxs[0], bys[0], bd[0], np.nan, np.nan, np.inf
    if n == 2:
        return 2, bxs[0], bys[0], bd[0], bxs[1], bys[1], bd[1]
    cxm = 0.0
    cym = 0.0
    for j in range(n):
        cxm += bxs[j]
        cym += bys[j]
    cxm /= n
    cym /= n
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for j in range(n):
        dx = bxs[j] - cxm
        dy = bys[j] - cym
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    half = 0.5 * (sxx - syy)
    root = np.sqrt(half * half + sxy * sxy)
    lam1 = 0.5 * (sxx + syy) + root
    lam2 = 0.5 * (sxx + syy) - root
    if lam1 <= 0.0 or lam2 > ELONGATION * lam1:  # a corner or a blob: the two nearest, as Censi's
        return 2, bxs[0], bys[0], bd[0], bxs[1], bys[1], bd[1]
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    ux = np.cos(phi)
    uy = np.sin(phi)
    lo = np.inf
    hi = -np.inf
    for j in range(n):
        t = (bxs[j] - cxm) * ux + (bys[j] - cym) * uy
        lo = min(lo, t)
        hi = max(hi, t)
    return n, cxm + lo * ux, cym + lo * uy, bd[0], cxm + hi * ux, cym + hi * uy, bd[1]


@njit(cache=True)
def _window_line(table, data, geom, nix, niy, window, occ, ax0, ay0, d2a, bxs, bys, bd):
    """The total-least-squares line through the occupied cell means within ``window`` cells of cell
    (nix, niy), each weighted by its hits: on a surface that straddles two rows of cells, both rows
    count in proportion to the hits they took, so the line runs along the surface (k nearest means may
    take three of one row and two of the other and tilt). Falls back to the two nearest (bxs, bys, bd)
    where the means do not lie along a line."""
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    msk = (1 << shift) - 1
    sw = 0.0
    sx = 0.0
    sy = 0.0
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for yy in range(niy - window, niy + window + 1):
        for xx in range(nix - window, nix + window + 1):
            w = _hit_count(table, data, shift, msk, xx, yy, occ)
            if w <= 0.0:
                continue
            x, y = cell_mean_xy(table, data, ox, oy, res, shift, msk, xx, yy)
            sw += w
            sx += w * x
            sy += w * y
    if sw <= 0.0:
        return 1, ax0, ay0, d2a, np.nan, np.nan, np.inf
    cxm = sx / sw
    cym = sy / sw
    cnt = 0
    for yy in range(niy - window, niy + window + 1):
        for xx in range(nix - window, nix + window + 1):
            w = _hit_count(table, data, shift, msk, xx, yy, occ)
            if w <= 0.0:
                continue
            x, y = cell_mean_xy(table, data, ox, oy, res, shift, msk, xx, yy)
            dx = x - cxm
            dy = y - cym
            sxx += w * dx * dx
            sxy += w * dx * dy
            syy += w * dy * dy
            cnt += 1
    two = 2 if bd[1] < np.inf else 1
    if cnt < 3:
        return two, bxs[0], bys[0], bd[0], bxs[1], bys[1], bd[1]
    half = 0.5 * (sxx - syy)
    root = np.sqrt(half * half + sxy * sxy)
    lam1 = 0.5 * (sxx + syy) + root
    lam2 = 0.5 * (sxx + syy) - root
    if lam1 <= 0.0 or lam2 > ELONGATION * lam1:
        return two, bxs[0], bys[0], bd[0], bxs[1], bys[1], bd[1]
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    ux = np.cos(phi)
    uy = np.sin(phi)
    lo = np.inf
    hi = -np.inf
    for yy in range(niy - window, niy + window + 1):
        for xx in range(nix - window, nix + window + 1):
            if _hit_count(table, data, shift, msk, xx, yy, occ) <= 0.0:
                continue
            x, y = cell_mean_xy(table, data, ox, oy, res, shift, msk, xx, yy)
            t = (x - cxm) * ux + (y - cym) * uy
            lo = min(lo, t)
            hi = max(hi, t)
    return cnt, cxm + lo * ux, cym + lo * uy, d2a, cxm + hi * ux, cym + hi * uy, bd[1]


@njit(cache=True, inline="always")
def cell_mean_xy(table, data, ox, oy, res, shift, msk, xx, yy):
    t = tile_id(table, shift, xx, yy)
    return ox + (xx + 0.5) * res + data[t, yy & msk, xx & msk, 1], oy + (yy + 0.5) * res + data[t, yy & msk, xx & msk, 2]


@njit(cache=True)
def correspondences(table, data, geom, world_pts, radius, occ, k=2, window=0):
    """``nearest_line`` (``k`` = 2: ``nearest_two``; ``window`` as there) for every point of float64
    (m, 2). Returns count int64 (m,), a float64 (m, 2), b float64 (m, 2) (NaN where missing)."""
    m = world_pts.shape[0]
    count = np.zeros(m, np.int64)
    a = np.full((m, 2), np.nan)
    b = np.full((m, 2), np.nan)
    for i in range(m):
        k_, ax, ay, _, bx, by, _ = nearest_line(table, data, geom, world_pts[i, 0], world_pts[i, 1], radius, occ, k, window)
        count[i] = k_
        a[i, 0] = ax
        a[i, 1] = ay
        b[i, 0] = bx
        b[i, 1] = by
    return count, a, b
