"""An occupancy map from scans at known poses: the map a perfect SLAM would make of a simulated log.

Counting model (as GMapping's): a cell's occupancy is hits / visits. Per scan, the cell holding a
beam's endpoint is hit once and the cells the beam crosses before it are visited once (each cell at
most once per scan; a hit wins over a crossing). A beam with no return at the maximum range clears
cells up to ``usable_range``; a dropout (range 0, NaN) says nothing. Cells with a ratio of at least
``occupied_ratio`` are occupied, the other visited ones free, the rest unknown.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..mapping.image import MapImage
from ..se2 import compose
from ..types import Scan

__all__ = ["map_from_scans"]


def _beams(pose: np.ndarray, scan: Scan, usable_range: float):
    """Laser origin (2,), unit directions (n, 2), lengths (n,), is_hit (n,) of the informative beams."""
    laser = compose(pose, scan.laser_offset)
    r = scan.ranges
    with np.errstate(invalid="ignore"):
        hit = scan.valid_mask() & (r <= usable_range)
        clear = np.isfinite(r) & (r >= scan.range_max) | (np.isfinite(r) & (r > usable_range))
    keep = hit | clear
    a = laser[2] + scan.angles()[keep]
    length = np.where(hit[keep], r[keep], usable_range)
    return laser[:2], np.column_stack((np.cos(a), np.sin(a))), length, hit[keep]


def map_from_scans(
    poses: np.ndarray,
    scans: Iterable[Scan],
    resolution: float = 0.05,
    *,
    usable_range: float = 20.0,
    occupied_ratio: float = 0.25,
    margin: float = 1.0,
) -> MapImage:
    """The occupancy map of ``scans`` taken at robot ``poses`` (n, 3) (see the module docstring)."""
    poses = np.asarray(poses, dtype=np.float64)
    scans = list(scans)
    if len(scans) != poses.shape[0]:
        raise ValueError(f"{len(scans)} scans but {poses.shape[0]} poses")
    beams = [_beams(p, s, usable_range) for p, s in zip(poses, scans)]
    pts = [o + d * ln[:, None] for o, d, ln, _ in beams] + [poses[:, :2]]
    allp = np.vstack(pts)
    lo = np.floor((allp.min(axis=0) - margin) / resolution) * resolution
    hi = allp.max(axis=0) + margin
    w, h = (np.ceil((hi - lo) / resolution)).astype(int)
    hits = np.zeros(h * w, dtype=np.int64)
    visits = np.zeros(h * w, dtype=np.int64)
    step = resolution / 2

    def cells(p: np.ndarray) -> np.ndarray:
        c = np.floor((p - lo) / resolution).astype(np.int64)
        return np.clip(c[:, 1], 0, h - 1) * w + np.clip(c[:, 0], 0, w - 1)

    for o, d, length, is_hit in beams:
        end = cells(o + d[is_hit] * length[is_hit, None])
        # Points every half cell along each beam, stopping half a cell short of a hit.
        free_len = np.where(is_hit, length - step, length)
        n = np.maximum(np.floor(free_len / step).astype(np.int64), 0)
        owner = np.repeat(np.arange(n.shape[0]), n)
        k = np.arange(owner.shape[0]) - np.repeat(np.cumsum(n) - n, n)
        t = (k + 0.5) * step
        free = np.setdiff1d(np.unique(cells(o + d[owner] * t[:, None])), end, assume_unique=True)
        end = np.unique(end)
        hits[end] += 1
        visits[end] += 1
        visits[free] += 1
    occ = np.full(h * w, np.nan)
    seen = visits > 0
    occ[seen] = np.where(hits[seen] >= occupied_ratio * visits[seen], 1.0, 0.0)
    return MapImage(occupancy=occ.reshape(h, w), resolution=float(resolution), origin=(float(lo[0]), float(lo[1]), 0.0))
