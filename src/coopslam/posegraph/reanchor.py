"""Whether the filter should go on from the back end's solution (``backend.reanchor_xy``).

A solution while mapping holds the loops found so far, and one of them may be false (an aisle matched
one over, or along itself): later loops contradict it, and the final solution drops it. The filter
must not go on from such a solution. So it goes on only where the solution explains what the robot
sees now far better than the filter's own trajectory does: the current scan is scored (GMapping's
likelihood score, the filter's matcher settings) in the map of the older nodes drawn at the filter's
poses, at the filter's pose, and in the same map drawn at the solved poses, at the solved pose. The
recent nodes, which both place alike around the robot, are left out of both maps. The solved score
must be ``backend.reanchor_evidence`` times the filter's: where a filter has drifted off its first
pass, its older map explains next to nothing of the scan (0-8 of about 200 endpoints on the office
floor, against 135-173 for the solution); a false loop in a hen house's repeated aisles scores
about as well as the filter (1.2-1.6 times), and the filter is left as it is.
"""

from __future__ import annotations

import numpy as np

from ..config import Config
from ..kernels.scoring import score_with_params
from ..mapping.render import draw_scans

__all__ = ["solution_explains_better"]


def solution_explains_better(scans: list, chain: np.ndarray, solved: np.ndarray, sensor: np.ndarray,
                             points: np.ndarray, config: Config, params: np.ndarray) -> bool:
    """``scans`` ((sensor, endpoints, hit) per node, base frame), the filter's poses ``chain`` and the
    solved ``solved`` of the same nodes (n, 3), the current (last) node's laser ``sensor`` and matched
    endpoints ``points`` (m, 2), the matcher's parameter vector ``params``: True where the current scan
    scores ``backend.reanchor_evidence`` times higher against the older nodes' map at the solved poses
    than at the filter's."""
    older = len(chain) - config.backend.loop_min_gap_nodes
    if older <= 0:
        return False
    sensor = np.asarray(sensor, dtype=np.float64)
    points = np.ascontiguousarray(points, dtype=np.float64)
    score = []
    for poses in (chain, solved):
        maps = draw_scans(scans[:older], poses[:older], config.map)
        s, _, _ = score_with_params(maps.tables[0], maps.data, maps.geom, np.asarray(poses[-1], dtype=np.float64),
                                    sensor, points, params)
        score.append(s)
    return bool(score[1] > config.backend.reanchor_evidence * score[0])
