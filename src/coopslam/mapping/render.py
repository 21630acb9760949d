"""Occupancy images from maps: a filter's map as probabilities, and the exported map drawn again from a
trajectory with the export settings."""

from __future__ import annotations

import numpy as np

from ..config import MapConfig
from .grid import MapSet
from .image import MapImage

__all__ = ["map_image", "count_image", "renders_export", "render_map", "draw_scans", "count_scans"]


def map_image(maps: MapSet, k: int) -> MapImage:
    """Map k of ``maps`` as occupancy probabilities (NaN where never observed)."""
    lo, origin = maps.dense(k, 0)
    unknown = np.abs(lo) < 1e-6
    unknown &= maps.dense(k, 3)[0] == 0
    p = np.empty(lo.shape, np.float64)  # computed in place: a hen house at 2 cm is millions of cells
    np.negative(lo, out=lo)
    np.exp(lo, out=lo)
    lo += 1.0
    np.divide(1.0, lo, out=p)
    p[unknown] = np.nan
    return MapImage(occupancy=p, resolution=maps.resolution, origin=(origin[0], origin[1], 0.0))


def count_image(maps: MapSet, k: int, hit_ratio: float) -> MapImage:
    """Map k of ``maps``, drawn by :meth:`MapSet.count`, as GMapping's ROS node publishes it: 1 (occupied)
    where hits / visits > ``hit_ratio``, 0 (free) where visited otherwise, NaN where never visited."""
    visits, origin = maps.dense(k, 0)
    hits = maps.dense(k, 3)[0]
    p = np.full(visits.shape, np.nan)
    seen = visits > 0
    p[seen] = hits[seen] > hit_ratio * visits[seen]
    return MapImage(occupancy=p, resolution=maps.resolution, origin=(origin[0], origin[1], 0.0))


def renders_export(mc: MapConfig) -> bool:
    """Whether the exported map differs from the filter's own (and is drawn again by :func:`render_map`)."""
    return (not mc.filter_free_space or mc.export_model == "counts" or mc.export_cell_size != mc.resolution
            or mc.export_free_margin != mc.free_margin or mc.export_free_logodds != mc.l_free)


def render_map(scans, poses: np.ndarray, mc: MapConfig) -> MapImage:
    """The exported map: ``scans`` ((sensor, endpoints, hit) in the base frame, as the filter inserted
    them) drawn into one fresh map at ``poses`` with the export settings (cell size, free margin, the
    log-odds of a traversed cell).

    The filter's maps serve its matching: there a free margin hurts (thicker faces pull the matches).
    What a person measures is different: beams that graze a wire-mesh face on their way down an aisle
    clear the face's cells, and a margin that grows at grazing incidence keeps them (``bench/gtposes.py``).
    GMapping's ROS node draws its published map the same way, from the best particle's trajectory; with
    ``export_model: counts`` also by its rule (:func:`count_scans`, :func:`count_image`)."""
    if mc.export_model == "counts":
        return count_image(count_scans(scans, poses, mc.export_cell_size, mc.tile_size), 0, mc.export_hit_ratio)
    maps = draw_scans(scans, poses, mc, mc.export_cell_size, mc.export_free_logodds, mc.export_free_margin)
    return map_image(maps, 0)


def draw_scans(scans, poses: np.ndarray, mc: MapConfig, resolution: float | None = None,
               l_free: float | None = None, free_margin: float | None = None, free_space: bool = True,
               n_maps: int = 1) -> MapSet:
    """One map of ``scans`` ((sensor, endpoints, hit) in the base frame) drawn at ``poses`` (k, 3), with
    the map settings ``mc``; ``resolution``, ``l_free`` and ``free_margin`` replace the filter's own, and
    ``free_space`` False writes the hits only. Drawn into map 0 of a set of ``n_maps`` (the rest empty)."""
    res = mc.resolution if resolution is None else resolution
    lf = mc.l_free if l_free is None else l_free
    margin = mc.free_margin if free_margin is None else free_margin
    maps = MapSet(n_maps, res, mc.tile_size)
    for pose, sensor, pts, hit in _prepared(maps, scans, poses):
        maps.insert(0, pose, sensor, pts, hit, mc.l_occ, lf, mc.l_min, mc.l_max, margin, free_space)
    return maps


def count_scans(scans, poses: np.ndarray, resolution: float, tile_size: int = 16) -> MapSet:
    """One map of ``scans`` ((sensor, endpoints, hit) in the base frame) counted at ``poses`` (k, 3),
    GMapping's way (:meth:`MapSet.count`)."""
    maps = MapSet(1, resolution, tile_size)
    for pose, sensor, pts, hit in _prepared(maps, scans, poses):
        maps.count(0, pose, sensor, pts, hit)
    return maps


def _prepared(maps: MapSet, scans, poses: np.ndarray):
    """Each scan as (pose, sensor, endpoints, hit), float64, with ``maps`` grown to cover it first."""
    for (sensor, pts, hit), pose in zip(scans, np.asarray(poses, dtype=np.float64)):
        sensor = np.asarray(sensor, dtype=np.float64)
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        maps.prepare(pose[None, :], sensor, pts)
        yield pose, sensor, pts, hit
