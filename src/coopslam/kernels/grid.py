"""Cell access and scan insertion on the copy-on-write tiled grid (layout in :mod:`coopslam.kernels`)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["CHANNELS", "cell_logodds", "cell_mean", "insert_scan", "count_scan"]

# per-cell channels of ``data`` (layout in :mod:`coopslam.kernels`)
CHANNELS = 4


@njit(cache=True, nogil=True, inline="always")
def tile_id(table, shift, ix, iy):
    """Tile id of global cell (ix, iy), or -1 outside the table or for an unwritten tile."""
    if ix < 0 or iy < 0:
        return -1
    tx = ix >> shift
    ty = iy >> shift
    if ty >= table.shape[0] or tx >= table.shape[1]:
        return -1
    return table[ty, tx]


@njit(cache=True, nogil=True, inline="always")
def occupied_tile(table, data, shift, msk, ix, iy, occ):
    """Tile id of global cell (ix, iy) where the cell's log-odds exceed ``occ``; -1 elsewhere (no tile,
    or not occupied). ``msk``: (1 << shift) - 1."""
    t = tile_id(table, shift, ix, iy)
    if t >= 0 and data[t, iy & msk, ix & msk, 0] <= occ:
        return -1
    return t


@njit(cache=True, nogil=True)
def cell_logodds(table, data, shift, ix, iy):
    """Log-odds of cell (ix, iy); 0.0 (unknown) where nothing was written."""
    t = tile_id(table, shift, ix, iy)
    if t < 0:
        return 0.0
    m = (1 << shift) - 1
    return data[t, iy & m, ix & m, 0]


@njit(cache=True, nogil=True)
def cell_mean(table, data, geom, ix, iy):
    """World position of the mean endpoint of cell (ix, iy) (its centre if it was never hit)."""
    shift = int(geom[3])
    res = geom[2]
    x = geom[0] + (ix + 0.5) * res
    y = geom[1] + (iy + 0.5) * res
    t = tile_id(table, shift, ix, iy)
    if t >= 0:
        m = (1 << shift) - 1
        x += data[t, iy & m, ix & m, 1]
        y += data[t, iy & m, ix & m, 2]
    return x, y


@njit(cache=True, nogil=True)
def _writable(table, data, stamp, refcount, free_ids, n_free, tx, ty):
    """Tile id at (tx, ty) owned by this map alone: copies a shared tile, allocates a new one; -1 if the
    free stack is empty (the caller sizes it so that this does not happen)."""
    t = table[ty, tx]
    if t >= 0 and refcount[t] == 1:
        return t
    k = n_free[0] - 1
    if k < 0:
        return -1
    new = free_ids[k]
    n_free[0] = k
    if t >= 0:
        data[new] = data[t]
        stamp[new] = stamp[t]
        refcount[t] -= 1
    else:
        data[new] = 0.0
        stamp[new] = 0
    refcount[new] = 1
    table[ty, tx] = new
    return new


@njit(cache=True, nogil=True)
def _incidence_sine(pts, hit, sensor, i):
    """sin of the angle between beam i and the surface it hit, the surface through the neighbouring hit
    endpoints (i - 1, i + 1, or one of them and i); at least 0.1 (a margin grows at most tenfold)."""
    m = pts.shape[0]
    lo = i - 1 if i > 0 and hit[i - 1] else i
    hi = i + 1 if i + 1 < m and hit[i + 1] else i
    if lo == hi:
        return 1.0
    tx = pts[hi, 0] - pts[lo, 0]
    ty = pts[hi, 1] - pts[lo, 1]
    bx = pts[i, 0] - sensor[0]
    by = pts[i, 1] - sensor[1]
    tn = np.sqrt(tx * tx + ty * ty)
    bn = np.sqrt(bx * bx + by * by)
    if tn == 0.0 or bn == 0.0:
        return 1.0
    return max(abs(tx * by - ty * bx) / (tn * bn), 0.1)


@njit(cache=True, nogil=True, inline="always")
def _laser_cell(geom, pose, sensor):
    """The pose's cos and sin, the laser's world position and its cell: (c, s, sx, sy, x0, y0)."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    sx = pose[0] + c * sensor[0] - s * sensor[1]
    sy = pose[1] + s * sensor[0] + c * sensor[1]
    return c, s, sx, sy, int(np.floor((sx - geom[0]) / geom[2])), int(np.floor((sy - geom[1]) / geom[2]))


@njit(cache=True, nogil=True, inline="always")
def _bresenham_start(x0, y0, x1, y1):
    """Bresenham's line walk from cell (x0, y0) to (x1, y1): (ddx = |dx|, ddy = -|dy|, the signs, the error)."""
    ddx = abs(x1 - x0)
    ddy = -abs(y1 - y0)
    return ddx, ddy, 1 if x0 < x1 else -1, 1 if y0 < y1 else -1, ddx + ddy


@njit(cache=True, nogil=True, inline="always")
def _bresenham_step(x, y, err, ddx, ddy, stx, sty):
    """One step of Bresenham's line walk (ddx = |dx|, ddy = -|dy|, st the signs): the next cell and error."""
    e2 = 2 * err
    if e2 >= ddy:
        err += ddy
        x += stx
    if e2 <= ddx:
        err += ddx
        y += sty
    return x, y, err


@njit(cache=True, nogil=True, inline="always")
def _add_endpoint(data, t, cy, cx, wx, wy, cell_x, cell_y):
    """Count an endpoint at (wx, wy) in its cell (channel 3) and move the cell's endpoint mean (1, 2)
    towards it; (cell_x, cell_y): the cell's centre."""
    n = data[t, cy, cx, 3] + 1.0
    data[t, cy, cx, 3] = n
    data[t, cy, cx, 1] += (wx - cell_x - data[t, cy, cx, 1]) / n
    data[t, cy, cx, 2] += (wy - cell_y - data[t, cy, cx, 2]) / n


@njit(cache=True, nogil=True)
def insert_scan(table, data, stamp, refcount, free_ids, n_free, geom, pose, sensor, pts, hit, marker,
                l_occ, l_free, l_min, l_max, margin, free_space=True):
    """Insert one scan into one particle's map (in place), copying shared tiles on first write.

    pose: float64 (3,) robot pose in the world. sensor: float64 (2,) laser origin in the base frame.
    pts: float64 (m, 2) beam endpoints in the base frame; hit: bool (m,), False for beams clipped at the
    usable range (free space only). marker: int32 > every earlier marker of this map (update marker).
    Hit cells first (log-odds += l_occ once, endpoint mean updated for every endpoint), then the free
    cells of every ray by Bresenham, endpoint cell excluded, skipping cells already updated in this scan.
    A free cell already at ``l_min`` is left alone (the update would not change it), so a ray through
    saturated free space in a tile shared with other maps does not copy that tile: in mapped areas most
    of a scan's free footprint is saturated, and copies stay with the cells a scan really changes.
    margin (m): a hit beam's free ray stops margin * (1 / sin(incidence) - 1) short of its endpoint (the
    cell of that stop point cleared, unless it is the endpoint's), the incidence from the neighbouring
    endpoints (see :func:`_incidence_sine`): nothing at normal incidence, about margin / sin(incidence)
    at grazing incidence. A beam that grazes a
    surface runs through the cells of that surface for a long way before it ends on it, and would clear
    them; square to a surface, stopping short would only move the surface towards the sensor (a
    margin / sin rule does: house lengths read short, row lengths long). Clipped beams clear to their end.
    free_space False: the hit cells only, no free rays (GMapping's particle maps: a cell once hit stays
    occupied). Returns the number of cells written (or -1 if the free stack ran out).
    """
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    msk = (1 << shift) - 1
    ny = table.shape[0] << shift
    nx = table.shape[1] << shift
    c, s, sx, sy, x0, y0 = _laser_cell(geom, pose, sensor)
    m = pts.shape[0]
    ex = np.empty(m, np.int64)
    ey = np.empty(m, np.int64)
    written = 0
    for i in range(m):
        wx = pose[0] + c * pts[i, 0] - s * pts[i, 1]
        wy = pose[1] + s * pts[i, 0] + c * pts[i, 1]
        ix = int(np.floor((wx - ox) / res))
        iy = int(np.floor((wy - oy) / res))
        ex[i] = ix
        ey[i] = iy
        if not hit[i] or ix < 0 or iy < 0 or ix >= nx or iy >= ny:
            continue
        t = _writable(table, data, stamp, refcount, free_ids, n_free, ix >> shift, iy >> shift)
        if t < 0:
            return -1
        cy = iy & msk
        cx = ix & msk
        if stamp[t, cy, cx] != marker:
            stamp[t, cy, cx] = marker
            v = data[t, cy, cx, 0] + l_occ
            data[t, cy, cx, 0] = v if v < l_max else l_max
            written += 1
        _add_endpoint(data, t, cy, cx, wx, wy, ox + (ix + 0.5) * res, oy + (iy + 0.5) * res)
    if not free_space:
        return written
    for i in range(m):
        x1 = ex[i]
        y1 = ey[i]
        last = False  # the ray clears its last cell too (the one holding the stop point short of a hit)
        if hit[i] and margin > 0.0:
            bx = c * pts[i, 0] - s * pts[i, 1] + pose[0] - sx
            by = s * pts[i, 0] + c * pts[i, 1] + pose[1] - sy
            length = np.sqrt(bx * bx + by * by)
            along = margin * (1.0 / _incidence_sine(pts, hit, sensor, i) - 1.0)
            if length <= along:
                continue
            f = 1.0 - along / length
            x1 = int(np.floor((sx + f * bx - ox) / res))
            y1 = int(np.floor((sy + f * by - oy) / res))
            last = True
        ddx, ddy, stx, sty, err = _bresenham_start(x0, y0, x1, y1)
        x = x0
        y = y0
        last_tx = -1
        last_ty = -1
        t = -1
        own = False
        while True:
            end = x == x1 and y == y1
            if end and not last:
                break
            if x >= 0 and y >= 0 and x < nx and y < ny:
                tx = x >> shift
                ty = y >> shift
                if tx != last_tx or ty != last_ty:
                    t = table[ty, tx]
                    own = t >= 0 and refcount[t] == 1
                    last_tx = tx
                    last_ty = ty
                cy = y & msk
                cx = x & msk
                # a shared tile is copied only if the update changes the cell (not already saturated free)
                if not own and not (t >= 0 and data[t, cy, cx, 0] <= l_min):
                    t = _writable(table, data, stamp, refcount, free_ids, n_free, tx, ty)
                    if t < 0:
                        return -1
                    own = True
                if own and stamp[t, cy, cx] != marker:
                    stamp[t, cy, cx] = marker
                    v = data[t, cy, cx, 0] + l_free
                    data[t, cy, cx, 0] = v if v > l_min else l_min
                    written += 1
            if end:
                break
            x, y, err = _bresenham_step(x, y, err, ddx, ddy, stx, sty)
    return written


@njit(cache=True, nogil=True)
def count_scan(table, data, stamp, refcount, free_ids, n_free, geom, pose, sensor, pts, hit):
    """Count one scan into one map (in place), GMapping's way (its ``PointAccumulator`` with the matcher's
    generateMap on, as its ROS node draws the published map): channel 0 counts visits, channel 3 hits.

    Every beam visits each cell its ray crosses from the laser's cell on (Bresenham, the endpoint's cell
    excluded); a hit beam (``hit`` True) also visits its endpoint's cell, hits it and moves its endpoint
    mean (channels 1, 2). No update marker: a cell crossed by k beams of one scan gets k visits.
    A cell's occupancy is hits / visits. Arguments as :func:`insert_scan`'s. Returns the number of cell
    updates (or -1 if the free stack ran out)."""
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    msk = (1 << shift) - 1
    ny = table.shape[0] << shift
    nx = table.shape[1] << shift
    c, s, sx, sy, x0, y0 = _laser_cell(geom, pose, sensor)
    updates = 0
    for i in range(pts.shape[0]):
        wx = pose[0] + c * pts[i, 0] - s * pts[i, 1]
        wy = pose[1] + s * pts[i, 0] + c * pts[i, 1]
        x1 = int(np.floor((wx - ox) / res))
        y1 = int(np.floor((wy - oy) / res))
        ddx, ddy, stx, sty, err = _bresenham_start(x0, y0, x1, y1)
        x = x0
        y = y0
        while True:
            end = x == x1 and y == y1
            if end and not hit[i]:
                break
            if x >= 0 and y >= 0 and x < nx and y < ny:
                t = _writable(table, data, stamp, refcount, free_ids, n_free, x >> shift, y >> shift)
                if t < 0:
                    return -1
                cy = y & msk
                cx = x & msk
                data[t, cy, cx, 0] += 1.0
                updates += 1
                if end:
                    _add_endpoint(data, t, cy, cx, wx, wy, ox + (x + 0.5) * res, oy + (y + 0.5) * res)
            if end:
                break
            x, y, err = _bresenham_step(x, y, err, ddx, ddy, stx, sty)
    return updates


@njit(cache=True, nogil=True)
def scan_tiles_bbox(geom, poses, sensor, pts):
    """Cell bounding box (ix_min, iy_min, ix_max, iy_max) of the sensors and endpoints of one scan seen
    from each of ``poses`` (float64 (N, 3)): what the table must cover before insertion."""
    ox, oy, res = geom[0], geom[1], geom[2]
    lo_x = 1 << 62
    lo_y = 1 << 62
    hi_x = -(1 << 62)
    hi_y = -(1 << 62)
    for k in range(poses.shape[0]):
        c, s = np.cos(poses[k, 2]), np.sin(poses[k, 2])
        for i in range(-1, pts.shape[0]):
            px = sensor[0] if i < 0 else pts[i, 0]
            py = sensor[1] if i < 0 else pts[i, 1]
            wx = poses[k, 0] + c * px - s * py
            wy = poses[k, 1] + s * px + c * py
            ix = int(np.floor((wx - ox) / res))
            iy = int(np.floor((wy - oy) / res))
            lo_x = min(lo_x, ix)
            lo_y = min(lo_y, iy)
            hi_x = max(hi_x, ix)
            hi_y = max(hi_y, iy)
    return lo_x, lo_y, hi_x, hi_y
