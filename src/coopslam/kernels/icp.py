"""Point-to-point ICP against the map's cell means.

All work on the tiled grid (layout in :mod:`coopslam.kernels`); ``pts`` are float64 (m, 2) endpoints in
the robot base frame, poses are robot poses (x, y, theta) in the world, and ``prm`` is the matchers'
parameter vector (:mod:`.params`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .correspond import nearest_two, trim_threshold
from .params import Param
from .se2 import wrap_angle

__all__ = ["icp_match"]


@njit(cache=True, nogil=True)
def icp_match(table, data, geom, pose0, pts, prm):
    """Point-to-point ICP against the map's cell means: nearest mean per endpoint, closed-form SE(2)
    alignment (centroids + one rotation angle), same outlier rules and radius schedule as plicp_match.
    Returns (pose, iterations, converged, n_used, rms residual)."""
    occ = prm[Param.occ]
    maxd = prm[Param.max_distance]
    res = geom[2]
    m = pts.shape[0]
    pose = pose0.copy()
    q = np.empty((m, 2))
    a = np.empty((m, 2))
    ae = np.empty(m)
    radius = int(prm[Param.search_radius_cells])
    conv = False
    it = 0
    n_used = 0
    rms = np.nan
    for it in range(1, int(prm[Param.max_iterations]) + 1):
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
        if k < prm[Param.min_correspondences]:
            n_used = k
            break
        thr = trim_threshold(ae, k, prm[Param.trim_fraction])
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
        pose[2] = wrap_angle(pose[2] + dth)
        if step < prm[Param.epsilon_xy] and abs(dth) < prm[Param.epsilon_theta]:
            if radius == int(prm[Param.final_radius_cells]):
                conv = True
                break
        if step < 0.5 * res:
            radius = int(prm[Param.final_radius_cells])
    return pose, it, conv, n_used, rms
