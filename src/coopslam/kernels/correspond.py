"""Correspondence search for ICP: the nearest occupied cell means around a point, and the trimming of the
pairs' residuals."""

from __future__ import annotations

import numpy as np
from numba import njit

from .grid import occupied_tile

__all__ = ["nearest_two", "nearest_line", "correspondences", "trim_threshold", "ELONGATION"]

# a fitted line needs its points spread along it: across-variance at most this fraction of the along-variance
ELONGATION = 0.25


@njit(cache=True, nogil=True, inline="always")
def _window_centre(geom, wx, wy):
    """Map geometry unpacked (ox, oy, res, shift, tile mask) and the cell (ix, iy) of world point (wx, wy):
    the centre of the search window of :func:`nearest_two` and :func:`nearest_line`."""
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    return ox, oy, res, shift, (1 << shift) - 1, int(np.floor((wx - ox) / res)), int(np.floor((wy - oy) / res))


@njit(cache=True, nogil=True, inline="always")
def _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, wx, wy):
    """(tile id, mean x, mean y, squared distance to (wx, wy)) of cell (xx, yy) if its log-odds exceed
    ``occ``; (-1, 0, 0, inf) otherwise."""
    t = occupied_tile(table, data, shift, msk, xx, yy, occ)
    if t < 0:
        return -1, 0.0, 0.0, np.inf
    mx = ox + (xx + 0.5) * res + data[t, yy & msk, xx & msk, 1]
    my = oy + (yy + 0.5) * res + data[t, yy & msk, xx & msk, 2]
    return t, mx, my, (mx - wx) * (mx - wx) + (my - wy) * (my - wy)


@njit(cache=True, nogil=True)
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
            t, mx, my, d2 = _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, wx, wy)
            if t < 0:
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


@njit(cache=True, nogil=True)
def nearest_line(table, data, geom, wx, wy, radius, occ, k, window=0):
    """The line through the ``k`` occupied cell means nearest to (wx, wy) (window as in
    :func:`nearest_two`), as the segment a-b that spans their projections onto it: the total-least-squares
    line, so that on a surface two cells thick (a wire-mesh face hit at two depths) the line runs along
    the surface, where the two nearest means alone may lie across it. ``k`` <= 2 is :func:`nearest_two`.
    Returns (count, ax, ay, d2a, bx, by, d2b) like :func:`nearest_two`, d2a the squared distance to the
    nearest mean. Where the k means do not lie along a line (across-variance above ELONGATION times the
    along-variance: a corner, a blob) it returns the two nearest, count 2, as :func:`nearest_two` does.
    With ``window`` > 0 the line is fitted instead to every occupied mean within ``window`` cells of the
    nearest one, weighted by its hits (:func:`_window_line`), where those lie along a line; elsewhere
    (a corner, a post) the k nearest as without a window."""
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
            t, mx, my, d2 = _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, wx, wy)
            if t < 0:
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
        cnt, ax, ay, bx, by = _window_line(table, data, geom, nix, niy, window, occ)
        if cnt > 0:
            return cnt, ax, ay, bd[0], bx, by, bd[1]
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
    ok, ax, ay, bx, by = _tls_segment(bxs, bys, bd, n, False)
    if not ok:  # a corner or a blob: the two nearest, as Censi's
        return 2, bxs[0], bys[0], bd[0], bxs[1], bys[1], bd[1]
    return n, ax, ay, bd[0], bx, by, bd[1]


@njit(cache=True, nogil=True)
def _tls_segment(xs, ys, ws, n, weighted):
    """The total-least-squares line through the first ``n`` points (weighted by ``ws`` if ``weighted``),
    as the segment spanning their projections: (True, ax, ay, bx, by); (False, ...) where the points do
    not lie along a line (across-variance above ELONGATION times the along-variance: a corner, a blob)."""
    sw = 0.0
    cxm = 0.0
    cym = 0.0
    for j in range(n):
        w = ws[j] if weighted else 1.0
        sw += w
        cxm += w * xs[j]
        cym += w * ys[j]
    cxm /= sw
    cym /= sw
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for j in range(n):
        w = ws[j] if weighted else 1.0
        dx = xs[j] - cxm
        dy = ys[j] - cym
        sxx += w * dx * dx
        sxy += w * dx * dy
        syy += w * dy * dy
    half = 0.5 * (sxx - syy)
    root = np.sqrt(half * half + sxy * sxy)
    lam1 = 0.5 * (sxx + syy) + root
    lam2 = 0.5 * (sxx + syy) - root
    if lam1 <= 0.0 or lam2 > ELONGATION * lam1:
        return False, 0.0, 0.0, 0.0, 0.0
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    ux = np.cos(phi)
    uy = np.sin(phi)
    lo = np.inf
    hi = -np.inf
    for j in range(n):
        t = (xs[j] - cxm) * ux + (ys[j] - cym) * uy
        lo = min(lo, t)
        hi = max(hi, t)
    return True, cxm + lo * ux, cym + lo * uy, cxm + hi * ux, cym + hi * uy


@njit(cache=True, nogil=True)
def _window_line(table, data, geom, nix, niy, window, occ):
    """The total-least-squares line through the occupied cell means within ``window`` cells of cell
    (nix, niy), each weighted by its hits: on a noisy surface spread over two or three rows of cells
    every row counts in proportion to the hits it took, so the line runs along the surface (the k
    nearest means may take three of one row and two of another and tilt). Returns (cells used, ax, ay,
    bx, by); 0 cells where fewer than 3 take part or they do not lie along a line (its caller,
    :func:`nearest_line`, then fits the k nearest instead)."""
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    msk = (1 << shift) - 1
    side = 2 * window + 1
    xs = np.empty(side * side)
    ys = np.empty(side * side)
    ws = np.empty(side * side)
    cnt = 0
    for yy in range(niy - window, niy + window + 1):
        for xx in range(nix - window, nix + window + 1):
            t, mx, my, _ = _occupied_mean(table, data, ox, oy, res, shift, msk, xx, yy, occ, 0.0, 0.0)
            if t < 0:
                continue
            xs[cnt] = mx
            ys[cnt] = my
            ws[cnt] = data[t, yy & msk, xx & msk, 3]  # its hits
            cnt += 1
    if cnt < 3:
        return 0, 0.0, 0.0, 0.0, 0.0
    ok, ax, ay, bx, by = _tls_segment(xs, ys, ws, cnt, True)
    if not ok:
        return 0, 0.0, 0.0, 0.0, 0.0
    return cnt, ax, ay, bx, by


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def trim_threshold(err, n, trim):
    """|error| at or below which the best (1 - trim) of the first n entries lie."""
    if trim <= 0.0 or n == 0:
        return np.inf
    srt = np.sort(err[:n])
    keep = max(1, int(np.ceil((1.0 - trim) * n)))
    return srt[keep - 1]
