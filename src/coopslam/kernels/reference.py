"""Plain-NumPy twins of the numba kernels, on dense grids, for parity tests. Slow and simple on purpose.

Dense grids: ``logodds``, ``mean_dx``, ``mean_dy``, ``hits``: float64 (H, W), row = y cell, column = x
cell; ``origin`` (x, y) is the world position of the lower-left corner of cell (0, 0).
"""

from __future__ import annotations

import numpy as np

from .correspond import ELONGATION

__all__ = ["bresenham", "insert_scan_dense", "count_scan_dense", "score_scan_dense", "correspondences_dense", "plicp_match_dense",
           "plicp_information_dense", "icp_match_dense", "hillclimb_match_dense", "likelihood_grid_dense",
           "correlative_scores_dense"]


def bresenham(x0: int, y0: int, x1: int, y1: int) -> list[tuple[int, int]]:
    """Cells from (x0, y0) towards (x1, y1), the end cell excluded (integer Bresenham)."""
    out = []
    dx, dy = abs(x1 - x0), -abs(y1 - y0)
    sx, sy = (1 if x0 < x1 else -1), (1 if y0 < y1 else -1)
    err = dx + dy
    x, y = x0, y0
    while (x, y) != (x1, y1):
        out.append((x, y))
        e2 = 2 * err
        if e2 >= dy:
            err += dy
            x += sx
        if e2 <= dx:
            err += dx
            y += sy
    return out


def _world(pose, pts):
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.column_stack((pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]))


def _incidence_sine(pts, hit, sensor, i) -> float:
    """Twin of :func:`coopslam.kernels.grid._incidence_sine`."""
    lo = i - 1 if i > 0 and hit[i - 1] else i
    hi = i + 1 if i + 1 < len(pts) and hit[i + 1] else i
    if lo == hi:
        return 1.0
    t = pts[hi] - pts[lo]
    b = pts[i] - np.asarray(sensor, float)
    tn, bn = np.hypot(*t), np.hypot(*b)
    if tn == 0.0 or bn == 0.0:
        return 1.0
    return max(abs(t[0] * b[1] - t[1] * b[0]) / (tn * bn), 0.1)


def insert_scan_dense(grid: dict, origin, res, pose, sensor, pts, hit, l_occ, l_free, l_min, l_max, margin=0.0,
                      free_space=True) -> None:
    """Twin of :func:`coopslam.kernels.grid.insert_scan` on a dict of dense arrays (keys logodds,
    mean_dx, mean_dy, hits), in place."""
    lo, mdx, mdy, nh = grid["logodds"], grid["mean_dx"], grid["mean_dy"], grid["hits"]
    touched = np.zeros(lo.shape, bool)
    w = _world(pose, pts)
    s = _world(pose, np.asarray(sensor, float).reshape(1, 2))[0]
    cells = np.floor((w - origin) / res).astype(int)
    c0 = np.floor((s - origin) / res).astype(int)
    for (ix, iy), (wx, wy), h in zip(cells, w, hit):
        if not h:
            continue
        if not touched[iy, ix]:
            touched[iy, ix] = True
            lo[iy, ix] = min(l_max, lo[iy, ix] + l_occ)
        nh[iy, ix] += 1
        cx = origin[0] + (ix + 0.5) * res
        cy = origin[1] + (iy + 0.5) * res
        mdx[iy, ix] += ((wx - cx) - mdx[iy, ix]) / nh[iy, ix]
        mdy[iy, ix] += ((wy - cy) - mdy[iy, ix]) / nh[iy, ix]
    if not free_space:
        return
    for i, ((ix, iy), (wx, wy), h) in enumerate(zip(cells, w, hit)):
        if h and margin > 0.0:
            length = np.hypot(wx - s[0], wy - s[1])
            along = margin * (1.0 / _incidence_sine(pts, hit, sensor, i) - 1.0)
            if length <= along:
                continue
            f = 1.0 - along / length
            jx, jy = np.floor((s + f * (np.array([wx, wy]) - s) - origin) / res).astype(int)
            ray = bresenham(c0[0], c0[1], jx, jy) + [(jx, jy)]  # the stop point's cell too
        else:
            ray = bresenham(c0[0], c0[1], ix, iy)
        for x, y in ray:
            if not touched[y, x]:
                touched[y, x] = True
                lo[y, x] = max(l_min, lo[y, x] + l_free)


def count_scan_dense(grid: dict, origin, res, pose, sensor, pts, hit) -> None:
    """Twin of :func:`coopslam.kernels.grid.count_scan` on a dict of dense arrays (keys visits, mean_dx,
    mean_dy, hits), in place."""
    w = _world(pose, pts)
    s = _world(pose, np.asarray(sensor, float).reshape(1, 2))[0]
    cells = np.floor((w - origin) / res).astype(int)
    c0 = np.floor((s - origin) / res).astype(int)
    for (ix, iy), (wx, wy), h in zip(cells, w, hit):
        for x, y in bresenham(c0[0], c0[1], ix, iy):
            grid["visits"][y, x] += 1
        if h:
            grid["visits"][iy, ix] += 1
            grid["hits"][iy, ix] += 1
            n = grid["hits"][iy, ix]
            grid["mean_dx"][iy, ix] += ((wx - (origin[0] + (ix + 0.5) * res)) - grid["mean_dx"][iy, ix]) / n
            grid["mean_dy"][iy, ix] += ((wy - (origin[1] + (iy + 0.5) * res)) - grid["mean_dy"][iy, ix]) / n


def _cell_means(grid, origin, res, ix, iy):
    h, w = grid["logodds"].shape
    inside = (ix >= 0) & (iy >= 0) & (ix < w) & (iy < h)
    jx, jy = np.clip(ix, 0, w - 1), np.clip(iy, 0, h - 1)
    lo = np.where(inside, grid["logodds"][jy, jx], 0.0)
    mx = origin[0] + (ix + 0.5) * res + np.where(inside, grid["mean_dx"][jy, jx], 0.0)
    my = origin[1] + (iy + 0.5) * res + np.where(inside, grid["mean_dy"][jy, jx], 0.0)
    return lo, mx, my


def score_scan_dense(grid, origin, res, pose, sensor, pts, kernel, occ, score_sigma, lik_sigma, null_lik, step,
                     free_check=True):
    """Twin of :func:`coopslam.kernels.scoring.score_scan`."""
    pts = pts[::step]
    w = _world(pose, pts)
    s = _world(pose, np.asarray(sensor, float).reshape(1, 2))[0]
    b = w - s
    bn = np.hypot(b[:, 0], b[:, 1])
    bn[bn == 0] = np.inf
    cell = np.floor((w - origin) / res).astype(int)
    f = np.rint(-1.41421356 * b / bn[:, None]).astype(int)
    best = np.full(len(w), np.inf)
    for yy in range(-kernel, kernel + 1):
        for xx in range(-kernel, kernel + 1):
            ix, iy = cell[:, 0] + xx, cell[:, 1] + yy
            lo, mx, my = _cell_means(grid, origin, res, ix, iy)
            lof, _, _ = _cell_means(grid, origin, res, ix + f[:, 0], iy + f[:, 1])
            ok = (lo > occ) & ~((lof > occ) & free_check)
            d2 = np.where(ok, (mx - w[:, 0]) ** 2 + (my - w[:, 1]) ** 2, np.inf)
            best = np.minimum(best, d2)
    found = np.isfinite(best)
    score = float(np.exp(-best[found] / score_sigma).sum())
    loglik = float((-best[found] / lik_sigma).sum() + (~found).sum() * null_lik / lik_sigma)
    return score, loglik, int(found.sum())


def correspondences_dense(grid, origin, res, world_pts, radius, occ, k=2, nearest_d2=False, window=0):
    """Twin of :func:`coopslam.kernels.correspond.correspondences` (ties broken in the same scan order;
    ``k`` > 2: the fitted line of :func:`~coopslam.kernels.correspond.nearest_line`, with ``window`` > 0
    the hit-weighted line through the means within ``window`` cells of the nearest). With
    ``nearest_d2`` also the squared distance to the nearest mean (inf where none)."""
    cell = np.floor((world_pts - origin) / res).astype(int)
    cand_d2, cand_x, cand_y, offs = [], [], [], []
    for yy in range(-radius, radius + 1):
        for xx in range(-radius, radius + 1):
            offs.append((xx, yy))
            lo, mx, my = _cell_means(grid, origin, res, cell[:, 0] + xx, cell[:, 1] + yy)
            d2 = (mx - world_pts[:, 0]) ** 2 + (my - world_pts[:, 1]) ** 2
            cand_d2.append(np.where(lo > occ, d2, np.inf))
            cand_x.append(mx)
            cand_y.append(my)
    d2 = np.stack(cand_d2, axis=1)
    xs, ys = np.stack(cand_x, axis=1), np.stack(cand_y, axis=1)
    kk = max(k, 2)
    order = np.argsort(d2, axis=1, kind="stable")[:, :kk]
    rows = np.arange(len(world_pts))[:, None]
    dd = d2[rows, order]
    qx, qy = xs[rows, order], ys[rows, order]
    count = np.isfinite(dd).sum(axis=1)
    a = np.column_stack((qx[:, 0], qy[:, 0]))
    b = np.column_stack((qx[:, 1], qy[:, 1]))
    if k > 2:
        a, b, count = _fitted_segments(qx, qy, np.isfinite(dd), count, a, b)
        if window > 0:  # the window's line where it is one, else the k nearest's
            nearest = cell + np.array(offs)[order[:, 0]]
            a, b, count = _window_segments(grid, origin, res, nearest, np.isfinite(dd[:, 0]), window, occ, count, a, b)
    a[count < 1] = np.nan
    b[count < 2] = np.nan
    return (count, a, b, dd[:, 0]) if nearest_d2 else (count, a, b)


def _principal(sxx, sxy, syy):
    """Eigenvalues (larger, smaller) of the scatter matrix [[sxx, sxy], [sxy, syy]] (arrays) and the
    unit direction (ux, uy) of the larger, as :func:`coopslam.kernels.correspond._tls_segment` has them."""
    half = 0.5 * (sxx - syy)
    root = np.sqrt(half * half + sxy * sxy)
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    return 0.5 * (sxx + syy) + root, 0.5 * (sxx + syy) - root, np.cos(phi), np.sin(phi)


def _window_segments(grid, origin, res, nearest, found, window, occ, count, a, b):
    """Twin of :func:`coopslam.kernels.correspond._window_line`: per row, the hit-weighted total-least-
    squares segment through the occupied means within ``window`` cells of cell ``nearest``; the given
    a-b and count (the k nearest's fit) where fewer than 3 cells take part or they do not lie along a line."""
    h, wd = grid["logodds"].shape
    xs, ys, ws = [], [], []
    for yy in range(-window, window + 1):
        for xx in range(-window, window + 1):
            ix, iy = nearest[:, 0] + xx, nearest[:, 1] + yy
            lo, mx, my = _cell_means(grid, origin, res, ix, iy)
            inside = (ix >= 0) & (iy >= 0) & (ix < wd) & (iy < h)
            hits = np.where(inside, grid["hits"][np.clip(iy, 0, h - 1), np.clip(ix, 0, wd - 1)], 0.0)
            xs.append(mx)
            ys.append(my)
            ws.append(np.where((lo > occ) & found, hits, 0.0))
    x, y, w = np.stack(xs, axis=1), np.stack(ys, axis=1), np.stack(ws, axis=1).astype(float)
    use = w > 0
    sw = w.sum(axis=1)
    cells = use.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = (w * x).sum(axis=1) / sw
        cy = (w * y).sum(axis=1) / sw
    dx = np.where(use, x - cx[:, None], 0.0)
    dy = np.where(use, y - cy[:, None], 0.0)
    sxx, sxy, syy = (w * dx * dx).sum(axis=1), (w * dx * dy).sum(axis=1), (w * dy * dy).sum(axis=1)
    lam1, lam2, ux, uy = _principal(sxx, sxy, syy)
    t = dx * ux[:, None] + dy * uy[:, None]
    lo_t = np.where(cells > 0, np.where(use, t, np.inf).min(axis=1), 0.0)
    hi_t = np.where(cells > 0, np.where(use, t, -np.inf).max(axis=1), 0.0)
    fit = found & (cells >= 3) & ~((lam1 <= 0.0) | (lam2 > ELONGATION * lam1))
    a, b, count = a.copy(), b.copy(), count.copy()
    a[fit] = np.column_stack((cx + lo_t * ux, cy + lo_t * uy))[fit]
    b[fit] = np.column_stack((cx + hi_t * ux, cy + hi_t * uy))[fit]
    count[fit] = cells[fit]
    return a, b, count


def _fitted_segments(qx, qy, valid, count, a, b):
    """The total-least-squares segment through each row's valid points (rows of 3 or more; rows of 2
    keep a-b); where the points do not lie along a line, a-b and count 2."""
    a, b, count = a.copy(), b.copy(), count.copy()
    many = count >= 3
    w = valid & many[:, None]
    n = np.maximum(w.sum(axis=1), 1)
    qx, qy = np.where(w, qx, 0.0), np.where(w, qy, 0.0)
    cx = qx.sum(axis=1) / n
    cy = qy.sum(axis=1) / n
    dx = np.where(w, qx - cx[:, None], 0.0)
    dy = np.where(w, qy - cy[:, None], 0.0)
    sxx, sxy, syy = (dx * dx).sum(axis=1), (dx * dy).sum(axis=1), (dy * dy).sum(axis=1)
    lam1, lam2, ux, uy = _principal(sxx, sxy, syy)
    t = dx * ux[:, None] + dy * uy[:, None]
    lo = np.where(many, np.where(w, t, np.inf).min(axis=1), 0.0)
    hi = np.where(many, np.where(w, t, -np.inf).max(axis=1), 0.0)
    fit = many & ~((lam1 <= 0.0) | (lam2 > ELONGATION * lam1))  # else the two nearest (a corner, a blob)
    a[fit] = np.column_stack((cx + lo * ux, cy + lo * uy))[fit]
    b[fit] = np.column_stack((cx + hi * ux, cy + hi * uy))[fit]
    count[many & ~fit] = 2
    return a, b, count


def _plicp_pairs_dense(grid, origin, res, pose, pts, radius, occ, max_distance, trim, extension, line_points,
                       line_window):
    """One correspondence pass of the twin at ``pose`` (the window's lines when line_window > 0): the
    trimmed pairs' residuals (k,), Jacobian rows (k, 3), and how many pairs there were before trimming."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    w = _world(pose, pts)
    count, a, b, d2a = correspondences_dense(grid, origin, res, w, radius, occ, line_points, nearest_d2=True,
                                              window=line_window)
    u = b - a
    un = np.hypot(u[:, 0], u[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.column_stack((-u[:, 1], u[:, 0])) / un[:, None]
        r = np.sum(n * (w - a), axis=1)
        along = n[:, 1] * (w[:, 0] - a[:, 0]) - n[:, 0] * (w[:, 1] - a[:, 1]) - 0.5 * un
        ok = (count >= 2) & (d2a <= 4 * max_distance**2) & (un >= 0.2 * res) & (np.abs(r) <= max_distance)
        ok &= np.abs(along) <= 0.5 * un + extension * res
    k = int(ok.sum())
    r, n, p = r[ok], n[ok], pts[ok]
    if trim > 0 and k > 0:
        thr = np.sort(np.abs(r))[max(1, int(np.ceil((1 - trim) * k))) - 1]
        keep = np.abs(r) <= thr
        r, n, p = r[keep], n[keep], p[keep]
    j = np.column_stack((n[:, 0], n[:, 1], n[:, 0] * (-s * p[:, 0] - c * p[:, 1]) + n[:, 1] * (c * p[:, 0] - s * p[:, 1])))
    return r, j, k


def plicp_match_dense(grid, origin, res, pose0, pts, occ, max_iterations, r0, r1, max_distance, trim, eps_xy,
                      eps_theta, min_corr, prior_xy, prior_theta, extension=1000.0, line_points=2, line_window=0):
    """Twin of :func:`coopslam.kernels.plicp.plicp_match`: the same algorithm, vectorized over points."""
    pose = np.array(pose0, dtype=float)
    radius = r0
    it, conv, n_used = 0, False, 0
    for it in range(1, max_iterations + 1):
        r, j, k = _plicp_pairs_dense(grid, origin, res, pose, pts, radius, occ, max_distance, trim, extension,
                                     line_points, line_window if radius == r1 else 0)
        if k < min_corr:
            n_used = k
            break
        n_used = len(r)
        h = j.T @ j
        h = h + np.diag([prior_xy, prior_xy, prior_theta]) + 1e-9 * np.trace(h) * np.eye(3)
        dth0 = (pose[2] - pose0[2] + np.pi) % (2 * np.pi) - np.pi
        g = j.T @ r + np.array([prior_xy, prior_xy, prior_theta]) * np.array([pose[0] - pose0[0], pose[1] - pose0[1], dth0])
        delta = -np.linalg.solve(h, g)
        pose = pose + delta
        pose[2] = (pose[2] + np.pi) % (2 * np.pi) - np.pi
        step = np.hypot(delta[0], delta[1])
        if step < eps_xy and abs(delta[2]) < eps_theta and radius == r1:
            conv = True
            break
        if step < 0.5 * res:
            radius = r1
    return pose, it, conv, n_used


def plicp_information_dense(grid, origin, res, pose, pts, occ, r1, max_distance, trim, min_corr, prior_xy,
                            prior_theta, extension=1000.0, line_points=2, line_window=0):
    """Twin of :func:`coopslam.kernels.plicp.plicp_information`: J^T J of one final-radius pass plus the prior."""
    _, j, k = _plicp_pairs_dense(grid, origin, res, np.asarray(pose, float), pts, r1, occ, max_distance, trim,
                                 extension, line_points, line_window)
    h = j.T @ j if k >= min_corr else np.zeros((3, 3))
    return h + np.diag([prior_xy, prior_xy, prior_theta])


def _trimmed(err, trim):
    """Mask of the residuals ``err`` (k,) at or below the trim threshold (all with ``trim`` 0)."""
    if trim <= 0 or len(err) == 0:
        return np.ones(len(err), bool)
    return err <= np.sort(err)[max(1, int(np.ceil((1 - trim) * len(err)))) - 1]


def icp_match_dense(grid, origin, res, pose0, pts, occ, max_iterations, r0, r1, max_distance, trim, eps_xy,
                    eps_theta, min_corr):
    """Twin of :func:`coopslam.kernels.icp.icp_match`: the nearest cell mean per point, the closed-form
    SE(2) alignment of the trimmed pairs; returns (pose, iterations, converged, n_used)."""
    pose = np.array(pose0, dtype=float)
    radius = r0
    it, conv, n_used = 0, False, 0
    for it in range(1, max_iterations + 1):
        w = _world(pose, pts)
        count, a, _, d2a = correspondences_dense(grid, origin, res, w, radius, occ, 2, nearest_d2=True)
        ok = (count >= 1) & (d2a <= max_distance**2)
        if ok.sum() < min_corr:
            n_used = int(ok.sum())
            break
        q, m, err = w[ok], a[ok], np.sqrt(d2a[ok])
        keep = _trimmed(err, trim)
        q, m = q[keep], m[keep]
        n_used = len(q)
        dq, dm = q - q.mean(axis=0), m - m.mean(axis=0)
        dth = np.arctan2(np.sum(dq[:, 0] * dm[:, 1] - dq[:, 1] * dm[:, 0]), np.sum(dq * dm))
        rot = np.array([[np.cos(dth), -np.sin(dth)], [np.sin(dth), np.cos(dth)]])
        moved = rot @ (pose[:2] - q.mean(axis=0)) + m.mean(axis=0)
        step = np.hypot(*(moved - pose[:2]))
        pose[:2] = moved
        pose[2] = (pose[2] + dth + np.pi) % (2 * np.pi) - np.pi
        if step < eps_xy and abs(dth) < eps_theta and radius == r1:
            conv = True
            break
        if step < 0.5 * res:
            radius = r1
    return pose, it, conv, n_used


def hillclimb_match_dense(grid, origin, res, pose0, sensor, pts, kernel, occ, score_sigma, lik_sigma, null_lik,
                          step, linear_step, angular_step, refinements):
    """Twin of :func:`coopslam.kernels.hillclimb.hillclimb_match` on :func:`score_scan_dense`: the six
    moves of the current steps, the best taken if it scores higher, else the steps halved; returns
    (pose, evaluations, best score). It tries all six moves every round, as GMapping does; the kernel
    skips the move back to where the last round came from, so it takes the same moves with fewer
    evaluations."""

    def score(pose):
        return score_scan_dense(grid, origin, res, pose, sensor, pts, kernel, occ, score_sigma, lik_sigma,
                                null_lik, step)[0]

    cur = np.array(pose0, dtype=float)
    cur_score = score(cur)
    ldelta, adelta = linear_step, angular_step
    refinement, best_score, evals = 0, -1.0, 1
    while True:
        if best_score >= cur_score:
            refinement += 1
            ldelta *= 0.5
            adelta *= 0.5
        best_score = cur_score
        best_local = cur.copy()
        for axis, sign in ((0, 1), (0, -1), (1, -1), (1, 1), (2, 1), (2, -1)):  # the kernel's order
            trial = cur.copy()
            trial[axis] += sign * (adelta if axis == 2 else ldelta)
            sc = score(trial)
            evals += 1
            if sc > cur_score:
                cur_score = sc
                best_local = trial
        cur = best_local
        if not (cur_score > best_score or refinement < refinements):
            break
    cur[2] = (cur[2] + np.pi) % (2 * np.pi) - np.pi
    return cur, evals, best_score


def likelihood_grid_dense(occupied: np.ndarray, radius: int, sigma: float) -> np.ndarray:
    """Twin of :func:`coopslam.kernels.correlative.likelihood_grid`: per cell, exp(-d^2 / 2 sigma^2) of
    the nearest occupied cell (d in cells) among those at most ``radius`` cells away in x and y."""
    h, w = occupied.shape
    oy, ox = np.nonzero(occupied)
    yy, xx = np.mgrid[0:h, 0:w]
    out = np.zeros((h, w))
    for y, x in zip(oy, ox):
        near = (np.abs(yy - y) <= radius) & (np.abs(xx - x) <= radius)
        v = np.exp(-((yy - y) ** 2 + (xx - x) ** 2) / (2.0 * sigma * sigma))
        out = np.where(near, np.maximum(out, v), out)
    return out


def correlative_scores_dense(grid: np.ndarray, origin, res: float, pts: np.ndarray, center, half_xy: int,
                             thetas: np.ndarray) -> np.ndarray:
    """Twin of :func:`coopslam.kernels.correlative.correlative_scores`: scores (n_theta, 2 half + 1,
    2 half + 1), rows = y offsets, columns = x offsets, by whole-cell shifts of the rotated scan."""
    h, w = grid.shape
    offs = np.arange(-half_xy, half_xy + 1)
    out = np.zeros((len(thetas), len(offs), len(offs)))
    if len(pts) == 0:
        return out
    for t, dth in enumerate(thetas):
        wpts = _world(np.array([center[0], center[1], center[2] + dth]), pts)
        cells = np.floor((wpts - np.asarray(origin, float)) / res).astype(int)
        cx = cells[:, 0][None, None, :] + offs[None, :, None]  # (1, nx, m)
        cy = cells[:, 1][None, None, :] + offs[:, None, None]  # (ny, 1, m)
        cx, cy = np.broadcast_arrays(cx, cy)
        inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
        vals = np.where(inside, grid[np.clip(cy, 0, h - 1), np.clip(cx, 0, w - 1)], 0.0)
        out[t] = vals.sum(axis=2) / len(pts)
    return out


# -- branch and bound (coopslam.kernels.branchbound) ------------------------------------------------

def pooled_grids_dense(grid: np.ndarray, depth: int) -> np.ndarray:
    """Twin of :func:`coopslam.kernels.branchbound.pooled_grids`: level d's cell (y, x) (stored at
    y + P, x + P, P = 2^depth - 1) is the maximum of the zero-padded grid over its 2^d x 2^d block,
    taken directly over the block."""
    h, w = grid.shape
    p = (1 << depth) - 1
    big = np.zeros((h + 2 * p, w + 2 * p))
    big[p: p + h, p: p + w] = grid
    out = np.zeros((depth + 1, h + p, w + p))
    for d in range(depth + 1):
        n = 1 << d
        for a in range(n):
            for b in range(n):
                out[d] = np.maximum(out[d], big[a: a + h + p, b: b + w + p])
    return out


def _tie_key(score, t, dx, dy):
    """The order of the searches (smaller is better): highest score, nearest the centre, lowest heading
    index, lowest dy, lowest dx."""
    return (-score, dx * dx + dy * dy, t, dy, dx)


def brute_force_search_dense(grid: np.ndarray, origin, res: float, pts: np.ndarray, center, half_x: int,
                             half_y: int, thetas: np.ndarray, min_score: float, rival_ratio: float = 0.0,
                             rival_r2: int = 0):
    """Twin of :func:`coopslam.kernels.branchbound.brute_force_search`, on the scores of
    :func:`correlative_scores_dense`."""
    nan = np.full(3, np.nan)
    if len(pts) == 0 or len(thetas) == 0 or half_x < 0 or half_y < 0:
        return nan, -np.inf, 0, False
    half = max(half_x, half_y)
    sc = correlative_scores_dense(grid, origin, res, pts, center, half, thetas)
    keys = [_tie_key(sc[t, dy + half, dx + half], t, dx, dy) for t in range(len(thetas))
            for dy in range(-half_y, half_y + 1) for dx in range(-half_x, half_x + 1)]
    nodes = len(keys)
    reach = [k for k in keys if -k[0] >= min_score]
    if not reach:
        return nan, -np.inf, nodes, False
    key = min(reach)
    _, _, t, dy, dx = key
    # a rival need not reach min_score itself
    rival = rival_ratio > 0 and any(-k[0] >= rival_ratio * -key[0] and (k[4] - dx) ** 2 + (k[3] - dy) ** 2 > rival_r2
                                    for k in keys)
    return np.array([center[0] + dx * res, center[1] + dy * res, center[2] + thetas[t]]), -key[0], nodes, rival


def branch_bound_search_dense(stack: np.ndarray, origin, res: float, pts: np.ndarray, center, half_x: int,
                              half_y: int, thetas: np.ndarray, min_score: float, rival_ratio: float = 0.0,
                              rival_r2: int = 0):
    """Twin of :func:`coopslam.kernels.branchbound.branch_bound_search`: the same blocks in the same
    order, written as a recursion, each block's bound one vectorized lookup."""
    nan = np.full(3, np.nan)
    m = len(pts)
    if m == 0 or len(thetas) == 0 or half_x < 0 or half_y < 0:
        return nan, -np.inf, 0, False
    depth = stack.shape[0] - 1
    p = (1 << depth) - 1
    hp, wp = stack.shape[1:]
    cells = []
    for dth in thetas:
        th = center[2] + dth
        c, s = np.cos(th), np.sin(th)
        wx = center[0] + c * pts[:, 0] - s * pts[:, 1]
        wy = center[1] + s * pts[:, 0] + c * pts[:, 1]
        cells.append((np.floor((wx - origin[0]) / res).astype(int), np.floor((wy - origin[1]) / res).astype(int)))

    def bound(t, d, x0, y0):
        cx, cy = cells[t][0] + x0 + p, cells[t][1] + y0 + p
        inside = (cx >= 0) & (cx < wp) & (cy >= 0) & (cy < hp)
        acc = 0.0
        for v in np.where(inside, stack[d][np.clip(cy, 0, hp - 1), np.clip(cx, 0, wp - 1)], 0.0):
            acc += v  # in endpoint order, as the kernel sums
        return acc / m

    # best: the tie key of the best leaf so far; noted: (dx, dy, score) of the leaves that reached
    # rival_ratio times the best score when they were scored
    state = {"best": None, "nodes": 0, "noted": []}

    def best_score():
        return min_score if state["best"] is None else -state["best"][0]

    def may_win(b, t, d, x0, y0):
        best = state["best"]
        if best is None:
            return b >= min_score
        if b != -best[0]:
            return b > -best[0]
        size = 1 << d
        nearest = lambda lo, hi: 0 if lo <= 0 <= hi else min(abs(lo), abs(hi)) ** 2  # noqa: E731
        dist = nearest(x0, min(x0 + size - 1, half_x)) + nearest(y0, min(y0 + size - 1, half_y))
        if size == 1:
            return _tie_key(b, t, x0, y0) < best
        return (dist, t) <= best[1:3]

    def visit(t, d, x0, y0, b):
        wins = may_win(b, t, d, x0, y0)
        if not wins and not (rival_ratio > 0 and b >= rival_ratio * best_score()):
            return
        if d == 0:
            if wins:
                state["best"] = _tie_key(b, t, x0, y0)
            if rival_ratio > 0 and b >= rival_ratio * best_score():
                state["noted"].append((x0, y0, b))
            return
        cs = 1 << (d - 1)
        kids = [(x0 + j * cs, y0 + i * cs) for i in range(2) for j in range(2)
                if x0 + j * cs <= half_x and y0 + i * cs <= half_y]
        bounds = np.array([bound(t, d - 1, x, y) for x, y in kids])
        state["nodes"] += len(kids)
        for k in np.argsort(-bounds, kind="stable"):
            visit(t, d - 1, kids[k][0], kids[k][1], bounds[k])

    size = 1 << depth
    roots = [(t, x0, y0) for t in range(len(thetas)) for y0 in range(-half_y, half_y + 1, size)
             for x0 in range(-half_x, half_x + 1, size)]
    bounds = np.array([bound(t, depth, x0, y0) for t, x0, y0 in roots])
    state["nodes"] = len(roots)
    for r in np.argsort(-bounds, kind="stable"):
        t, x0, y0 = roots[r]
        visit(t, depth, x0, y0, bounds[r])
    best = state["best"]
    if best is None:
        return nan, -np.inf, state["nodes"], False
    _, _, t, dy, dx = best
    rival = rival_ratio > 0 and any(s >= rival_ratio * -best[0] and (x - dx) ** 2 + (y - dy) ** 2 > rival_r2
                                    for x, y, s in state["noted"])
    return (np.array([center[0] + dx * res, center[1] + dy * res, center[2] + thetas[t]]), -best[0],
            state["nodes"], rival)


def angular_step_value(max_range: float, res: float) -> float:
    """Twin of :func:`coopslam.kernels.branchbound.angular_step`."""
    if max_range <= 0.5 * res:
        return float(np.pi)
    return float(np.arccos(1.0 - res * res / (2.0 * max_range * max_range)))


def heading_offsets_dense(window: float, step: float) -> np.ndarray:
    """Twin of :func:`coopslam.kernels.branchbound.heading_offsets`."""
    if window <= 0.0 or step <= 0.0:
        return np.zeros(1)
    n = max(int(np.ceil(window / step - 1e-9)), 1)
    return np.arange(-n, n + 1) * (window / n)


__all__ += ["pooled_grids_dense", "brute_force_search_dense", "branch_bound_search_dense", "angular_step_value",
            "heading_offsets_dense"]


# -- the pose graph (coopslam.kernels.posegraph) ----------------------------------------------------

def normal_equations_dense(poses: np.ndarray, a: np.ndarray, b: np.ndarray, z: np.ndarray, info: np.ndarray,
                           weight: np.ndarray, slot: np.ndarray, n_slots: int):
    """Twin of :func:`coopslam.kernels.posegraph.normal_equations`: each edge's error and Jacobian
    written as matrices, J^T W J and J^T W e summed edge by edge."""
    rot_t = lambda t: np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])  # noqa: E731
    data = np.zeros(n_slots)
    g = np.zeros(3 * len(poses))
    for k in range(len(a)):
        pa, pb = poses[a[k]], poses[b[k]]
        rz, ra = rot_t(z[k, 2]), rot_t(pa[2])
        d = pb[:2] - pa[:2]
        dra = np.array([[-np.sin(pa[2]), np.cos(pa[2])], [-np.cos(pa[2]), -np.sin(pa[2])]])
        e = np.r_[rz @ (ra @ d - z[k, :2]), (pb[2] - pa[2] - z[k, 2] + np.pi) % (2 * np.pi) - np.pi]
        jac = np.zeros((3, 6))
        jac[:2, :2] = -rz @ ra
        jac[:2, 2] = rz @ dra @ d
        jac[2, 2] = -1.0
        jac[:2, 3:5] = rz @ ra
        jac[2, 5] = 1.0
        w = weight[k] * info[k]
        h = jac.T @ w @ jac
        idx = np.r_[3 * a[k] + np.arange(3), 3 * b[k] + np.arange(3)]
        g[idx] += jac.T @ w @ e
        np.add.at(data, slot[36 * k: 36 * (k + 1)], h.ravel())
    return data, g


__all__ += ["normal_equations_dense"]
