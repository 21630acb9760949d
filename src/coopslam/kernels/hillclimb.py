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


@njit(cache=True, nogil=True)
def _score(table, data, geom, pose, sensor, pts, prm):
    sc, _, _ = score_with_params(table, data, geom, pose, sensor, pts, prm)
    return sc


@njit(cache=True, nogil=True)
def hillclimb_match(table, data, geom, pose0, sensor, pts, prm, refinements=-1):
    """GMapping's ``ScanMatcher::optimize``: from the pose, try the six moves (+-x, +-y, +-theta) of the
    current step, go to the best if it scores higher, else halve the steps; stop after ``refinements``
    halvings without gain (``refinements`` < 0: the parameter vector's). Returns (pose, evaluations,
    converged, 0, best score). After a round that moved, the move straight back is not scored: it
    returns to the pose just left, which scored less (GMapping scores it again; the moves are the same)."""
    cur = pose0.copy()
    cur_score = _score(table, data, geom, cur, sensor, pts, prm)
    ldelta = prm[Param.linear_step]
    adelta = prm[Param.angular_step]
    refinement = 0
    best_score = -1.0
    evals = 1
    trial = np.empty(3)
    last = -1  # the move the last round took, at this step size (-1: none)
    while True:
        if best_score >= cur_score:
            refinement += 1
            ldelta *= 0.5
            adelta *= 0.5
            last = -1
        best_score = cur_score
        best_local = cur.copy()
        taken = -1
        for move in range(6):
            if last >= 0 and move == last ^ 1:
                continue  # back where the last round came from: it scored less than here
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
                taken = move
        cur[:] = best_local
        last = taken
        if not (cur_score > best_score or refinement < (prm[Param.refinements] if refinements < 0 else refinements)):
            break
    cur[2] = wrap_angle(cur[2])
    return cur, evals, True, 0, best_score
