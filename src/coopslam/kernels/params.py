"""The scan matchers' settings as the kernels take them: one float64 vector, its entries named once here.

:class:`MatchParams` lists the entries in the vector's order (``np.array(MatchParams(...))`` packs them;
:class:`coopslam.matching.base.ScanMatcher` does, from the validated :class:`~coopslam.config.MatcherConfig`),
and :data:`Param` is derived from that list: ``prm[Param.max_distance]`` is the entry ``max_distance`` of a
packed vector ``prm``, inside numba kernels as in Python (an ``IntEnum`` member is a compile-time integer
constant to numba).

numba's cache checks only the file a kernel is defined in: after reordering or renaming the entries
here, delete the kernels' cached compilations (``__pycache__/*.nbi``, ``*.nbc``) or they keep the old
indices.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

__all__ = ["MatchParams", "Param"]


class MatchParams(NamedTuple):
    """The matchers' settings, in the order of the kernels' parameter vector (all stored as float64)."""

    occ: float  # log-odds above which a cell counts as occupied
    # icp / plicp
    max_iterations: float
    search_radius_cells: float  # correspondence search radius of the first iterations (cells)
    final_radius_cells: float  # ... once a step moves less than half a cell
    max_distance: float  # m: residuals above are outliers
    trim_fraction: float  # worst inlier fraction dropped each iteration
    epsilon_xy: float  # m: converged when a step moves less ...
    epsilon_theta: float  # ... and turns less (rad)
    min_correspondences: float  # fewer pairs: the match failed
    prior_xy: float  # plicp: pull towards the prior pose, in units of one pair's information
    prior_theta: float
    # the likelihood (GMapping's likelihoodAndScore, :func:`coopslam.kernels.scoring.score_scan`)
    kernel: float  # cells searched around each endpoint
    score_sigma: float
    likelihood_sigma: float
    null_likelihood: float
    step: float  # every step-th endpoint is scored
    free_check: float  # 1: a candidate cell counts only where its neighbour back along the beam is free, 0: any
    # hillclimb
    linear_step: float  # m
    angular_step: float  # rad
    refinements: float  # step halvings without gain before it stops
    minimum_score: float  # below it the match failed
    # plicp: the coarse hill-climbing start
    coarse_refinements: float  # its step halvings (0: none)
    coarse_max_shift: float  # m: it moves the pose at most this far
    # plicp: the lines of its pairs
    line_extension: float  # cells a point may project past the end of its segment
    line_points: float  # cell means a line is fitted to (2: Censi's two nearest)
    line_window: float  # once close: the hit-weighted line of the means within this many cells (0: none)


Param = IntEnum("Param", MatchParams._fields, start=0)
Param.__doc__ = "Index of each entry of the parameter vector (``Param.occ == 0``), in MatchParams' order."
