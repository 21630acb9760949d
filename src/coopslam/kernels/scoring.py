"""Scan scoring against a tiled grid: GMapping's score and log-likelihood of a scan at a pose."""

from __future__ import annotations

import numpy as np
from numba import njit

from .grid import occupied_tile
from .params import Param

__all__ = ["score_scan", "score_with_params"]


@njit(cache=True, nogil=True)
def score_scan(table, data, geom, pose, sensor, pts, kernel, occ, score_sigma, lik_sigma, null_lik, step,
               free_check=True):
    """GMapping's ``likelihoodAndScore`` for one scan at one pose.

    For every ``step``-th endpoint (float64 (m, 2), base frame) the cells within ``kernel`` cells of its
    cell are searched for an occupied one (log-odds > occ) whose neighbour back along the beam
    (the beam's direction times 1.4, rounded to whole cells: towards the sensor) is not occupied; d is
    the distance from the endpoint to the nearest such cell's mean endpoint. ``free_check`` False: any
    occupied cell counts, as in GMapping's code as it runs (its neighbour's index comes out about half
    the map away, in cells never visited; docs/RESULTS.md, "GMapping fidelity"). Returns
    (score, loglik, n_matched) with
    score = sum exp(-d^2 / score_sigma) and loglik = sum(-d^2 / lik_sigma), or null_lik / lik_sigma for an
    endpoint without a match.
    """
    ox, oy, res, shift = geom[0], geom[1], geom[2], int(geom[3])
    msk = (1 << shift) - 1
    c, s = np.cos(pose[2]), np.sin(pose[2])
    sx = pose[0] + c * sensor[0] - s * sensor[1]
    sy = pose[1] + s * sensor[0] + c * sensor[1]
    score = 0.0
    loglik = 0.0
    nmatch = 0
    no_hit = null_lik / lik_sigma
    for i in range(0, pts.shape[0], step):
        wx = pose[0] + c * pts[i, 0] - s * pts[i, 1]
        wy = pose[1] + s * pts[i, 0] + c * pts[i, 1]
        bx = wx - sx
        by = wy - sy
        bn = np.sqrt(bx * bx + by * by)
        ix = int(np.floor((wx - ox) / res))
        iy = int(np.floor((wy - oy) / res))
        if bn > 0.0:
            fx = int(np.rint(-1.41421356 * bx / bn))
            fy = int(np.rint(-1.41421356 * by / bn))
        else:
            fx = 0
            fy = 0
        best = np.inf
        for yy in range(iy - kernel, iy + kernel + 1):
            for xx in range(ix - kernel, ix + kernel + 1):
                t = occupied_tile(table, data, shift, msk, xx, yy, occ)
                if t < 0:
                    continue
                cy = yy & msk
                cx = xx & msk
                if free_check and occupied_tile(table, data, shift, msk, xx + fx, yy + fy, occ) >= 0:
                    continue
                mx = ox + (xx + 0.5) * res + data[t, cy, cx, 1] - wx
                my = oy + (yy + 0.5) * res + data[t, cy, cx, 2] - wy
                d2 = mx * mx + my * my
                if d2 < best:
                    best = d2
        if best < np.inf:
            score += np.exp(-best / score_sigma)
            loglik += -best / lik_sigma
            nmatch += 1
        else:
            loglik += no_hit
    return score, loglik, nmatch


@njit(cache=True, nogil=True)
def score_with_params(table, data, geom, pose, sensor, pts, prm):
    """:func:`score_scan` with the settings of the parameter vector ``prm`` (:mod:`.params`):
    (score, loglik, n_matched)."""
    return score_scan(table, data, geom, pose, sensor, pts, int(prm[Param.kernel]), prm[Param.occ],
                      prm[Param.score_sigma], prm[Param.likelihood_sigma], prm[Param.null_likelihood],
                      int(prm[Param.step]), prm[Param.free_check] > 0.0)
