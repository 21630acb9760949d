"""GMapping's hill climbing on its scan score (``ScanMatcher::optimize``).

All work on the tiled grid (layout in :mod:`coopslam.kernels`); ``pts`` are float64 (m, 2) endpoints in
the robot base frame, poses are robot poses (x, y, theta) in the world, and ``prm`` is the matchers'
parameter vector (:mod:`.params`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .params import Param
from .scoring import score_with_params
from .se2 import wrap_angle

__all__ = ["hillclimb_match"]


@njit(cache=True)
def _score(table, data, geom, pose, sensor, pts, prm):
    sc, _, _ = score_with_params(table, data, geom, pose, sensor, pts, prm)
    return sc


@njit(cache=True)
def hillclimb_match(table, data, geom, pose0, sensor, pts, prm, refinements=-1):
    """GMapping's ``ScanMatcher::optimize``: from the pose, try the six moves (+-x, +-y, +-theta) of the
    current step, go to the best if it scores higher, else halve the steps; stop after ``refinements``
    halvings without gain (``refinements`` < 0: the parameter vector's). Returns (pose, evaluations,
    converged, 0, best score)."""
    cur = pose0.copy()
    cur_score = _score(table, data, geom, cur, sensor, pts, prm)
    ldelta = prm[Param.linear_step]
    adelta = prm[Param.angular_step]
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
        if not (cur_score > best_score or refinement < (prm[Param.refinements] if refinements < 0 else refinements)):
            break
    cur[2] = wrap_angle(cur[2])
    return cur, evals, True, 0, best_score
