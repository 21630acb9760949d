"""Every scan located again in the final map.

While mapping, a scan between two processed ones is matched against the best particle's map as it was
then: half of what it sees may not be mapped yet, and the map may still hold the errors the back end
later corrects. Once the processed scans' poses are final, they are drawn into one map, and each scan
is matched against it (the filter's matcher, from the pose the run gave it). Its coarse start goes
only ``backend.relocate_coarse_refinements`` halvings deep where that is set: a scan starts close to its
match, where the filter's particles start spread by the motion noise. A match that moves the
scan farther than ``backend.relocate_gate_xy`` or turns it more than ``relocate_gate_theta`` is not
taken: the scan keeps its pose. The gates are wider than the filter's track gates: a scan that
tracking against the growing map left off, the whole map corrects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..mapping.grid import MapSet
from ..matching.base import make_matcher
from ..se2 import relative

__all__ = ["relocate", "RelocateStats"]

MIN_POINTS = 20  # a scan with fewer matched endpoints keeps its pose


@dataclass
class RelocateStats:
    scans: int = 0
    moved: int = 0  # scans whose pose the match changed
    gated: int = 0  # matches that moved farther than the gates, not taken
    median_move_m: float = 0.0

    def as_dict(self) -> dict:
        return dict(vars(self))


def relocate(poses: np.ndarray, match_points: list, maps: MapSet, config: Config) -> tuple[np.ndarray, RelocateStats]:
    """Each pose of ``poses`` (n, 3) matched again in ``maps`` with the scan's ``match_points[i]``
    ((sensor, endpoints float32 (m, 2)) in the base frame: the points the filter matches); returns the
    new poses and what happened."""
    bc = config.backend
    out = np.array(poses, dtype=np.float64)
    todo = [i for i, (_, pts) in enumerate(match_points) if pts.shape[0] >= MIN_POINTS]
    stats = RelocateStats(scans=len(todo))
    if not todo:
        return out, stats
    mc = config.matcher
    if bc.relocate_coarse_refinements is not None:
        mc = mc.model_copy(update={"coarse_refinements": bc.relocate_coarse_refinements})
    matcher = make_matcher(mc, config.map)
    found, used = matcher.match_scans(maps.tables[0], maps.data, maps.geom, out[todo],
                                      np.array([match_points[i][0] for i in todo]), [match_points[i][1] for i in todo])
    d = relative(out[todo], found)
    step = np.hypot(d[:, 0], d[:, 1])
    inside = (step <= bc.relocate_gate_xy) & (np.abs(d[:, 2]) <= bc.relocate_gate_theta)
    take = used & inside
    out[np.asarray(todo)[take]] = found[take]
    stats.moved = int(take.sum())
    stats.gated = int((used & ~inside).sum())
    stats.median_move_m = float(np.median(step[take])) if take.any() else 0.0
    return out, stats
