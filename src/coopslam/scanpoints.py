"""A scan's beams as the mapper uses them: endpoints in the robot base frame and which are hits.

A beam with a return inside the sensor's range is a hit. Beams beyond ``usable_range`` are clipped to it
and clear free space only; beams with no return (at the maximum range, or +inf) clear free space out to
``no_return_free`` metres when that is set, and are dropped otherwise (GMapping drops them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .types import Scan

__all__ = ["ScanPoints", "scan_points"]


@dataclass(frozen=True, eq=False)
class ScanPoints:
    """pts: float64 (m, 2) endpoints in the base frame, contiguous; hit: bool (m,), False where the beam
    only clears free space; sensor: float64 (2,), the laser's origin in the base frame; invalid: beams
    dropped (no return, NaN, out of range); clipped: beams cut to the usable range."""

    pts: np.ndarray
    hit: np.ndarray
    sensor: np.ndarray
    invalid: int
    clipped: int

    @property
    def hits(self) -> int:
        return int(self.hit.sum())


def scan_points(scan: Scan, usable_range: float | None = None, no_return_free: float | None = None) -> ScanPoints:
    """The endpoints of ``scan``'s usable beams (see the module docstring)."""
    r = scan.ranges
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(r) & (r > max(scan.range_min, 0.0)) & (r < scan.range_max)
        if no_return_free is not None:
            free_only = (r >= scan.range_max) & (r > 0)
        else:
            free_only = np.zeros(r.shape, bool)
    rr = r.copy()
    hit = valid.copy()
    n_clip = 0
    if usable_range is not None:
        clip = valid & (r > usable_range)
        n_clip = int(clip.sum())
        rr[clip] = usable_range
        hit &= ~clip
    if no_return_free is not None:
        rr[free_only] = no_return_free if usable_range is None else min(no_return_free, usable_range)
        valid = valid | free_only
    a = scan.angles()[valid]
    rr = rr[valid]
    x, y = rr * np.cos(a), rr * np.sin(a)
    ox, oy, ot = scan.laser_offset
    c, s = np.cos(ot), np.sin(ot)
    pts = np.column_stack((ox + c * x - s * y, oy + s * x + c * y))
    sensor = np.ascontiguousarray(scan.laser_offset[:2], dtype=np.float64)
    return ScanPoints(np.ascontiguousarray(pts), np.ascontiguousarray(hit[valid]), sensor, int((~valid).sum()), n_clip)
