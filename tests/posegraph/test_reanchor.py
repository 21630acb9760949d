"""The filter goes on from a solution only where the solution explains the current scan far better than
the filter's own trajectory: a solution with the older nodes where the scans were taken counts, one
that moves them off does not."""

from __future__ import annotations

import numpy as np

from coopslam.config import preset
from coopslam.filter.rbpf import select_match_points
from coopslam.matching.base import make_matcher
from coopslam.posegraph.reanchor import solution_explains_better
from coopslam.se2 import compose
from tests.posegraph.test_backend import _laps, scans  # noqa: F401 (a fixture)


def _older_moved(poses: np.ndarray, gap: int, by: np.ndarray) -> np.ndarray:
    """``poses`` with every node but the last ``gap`` moved rigidly by ``by``."""
    out = poses.copy()
    out[:-gap] = compose(by, poses[:-gap]).reshape(-1, 3)
    return out


def test_only_a_solution_that_explains_the_scan_better_counts(scans):  # noqa: F811
    config = preset("improved")
    gap = config.backend.loop_min_gap_nodes
    truth = _laps()
    assert len(truth) > gap + 10
    off = _older_moved(truth, gap, np.array([0.25, -0.15, 0.03]))  # a drifted filter's older map
    sensor, pts, hit = scans[-1]
    points = select_match_points(pts, hit, config.matcher)
    params = make_matcher(config.matcher, config.map).params
    # the filter's older map is off, the solution puts it back: go on from the solution
    assert solution_explains_better(scans, off, truth, sensor, points, config, params)
    # ... unless it must explain more than a whole scan's worth better
    strict = config.updated({"backend": {"reanchor_evidence": 1e6}})
    assert not solution_explains_better(scans, off, truth, sensor, points, strict, params)
    # the filter is right and the solution (a false loop) moves the older map off: do not
    assert not solution_explains_better(scans, truth, off, sensor, points, config, params)
    # the same map both ways is no reason to move
    assert not solution_explains_better(scans, truth, truth, sensor, points, config, params)
    # too few nodes for an older map
    short = gap
    assert not solution_explains_better(scans[:short], truth[:short], truth[:short], sensor, points, config, params)
