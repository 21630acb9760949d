"""Submaps: a few consecutive processed scans drawn into one small map, in the frame of one of them.

A submap is drawn once, when its last scan is in, at the poses the filter had for its scans then, and
never changes after: what a loop closure moves is the submap as a whole, through its anchor scan. Each
keeps two views of its scans:

- the occupancy map at the filter's cell size (:class:`~coopslam.mapping.grid.MapSet`), which PL-ICP
  refines a match against;
- for the wide search, a likelihood grid at a coarser cell (``search_resolution``): each occupied cell
  blurred by a Gaussian (``search_sigma``), cut to the occupied cells within ``search_radius`` of the
  submap's centre, under a branch-and-bound matcher (:class:`~coopslam.matching.correlative.FastCorrelativeMatcher`);
- at the same coarse cell, where its scans have seen anything at all (free or occupied): the area it
  covers, whether a scan taken somewhere lies inside it (:meth:`Submap.coverage`).

The first two are held only for the submaps used last (:class:`SubmapViews`) and drawn again from the
submap's scans when needed after that: every submap of a long run overlapping the same floor would
otherwise each hold a map of it, and the memory would grow with the path, not the area.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..config import MapConfig
from ..mapping.grid import MapSet
from ..mapping.render import draw_scans
from ..matching.correlative import FastCorrelativeMatcher

__all__ = ["Submap", "SubmapViews", "draw_submap"]

VIEWS_HELD = 16  # submaps whose maps and search grids stay drawn


class SubmapViews:
    """The fine maps and search grids of the ``size`` submaps used last (an LRU cache); a submap
    asked for after that is drawn again from its scans, the same way, so it gives the same answers."""

    def __init__(self, mc: MapConfig, search_resolution: float, search_sigma: float, search_radius: float,
                 depth: int, size: int = VIEWS_HELD):
        self.mc = mc
        self.grid = (search_resolution, search_sigma, search_radius, depth)
        self.size = size
        self._held: OrderedDict[int, tuple[MapSet, FastCorrelativeMatcher | None]] = OrderedDict()
        self.drawn = 0  # how many times a submap was drawn (the first time, and again after being let go)

    def get(self, s: "Submap") -> tuple[MapSet, FastCorrelativeMatcher | None]:
        key = s.index  # unique among the submaps of one cache
        if key in self._held:
            self._held.move_to_end(key)
            return self._held[key]
        return self._draw(s)

    def _draw(self, s: "Submap") -> tuple[MapSet, FastCorrelativeMatcher | None]:
        resolution, sigma, radius, depth = self.grid
        maps = draw_scans(s.scans, s.poses, self.mc)
        views = (maps, _search_grid(maps, self.mc, s.centre, resolution, sigma, radius, depth))
        self._held[s.index] = views
        self.drawn += 1
        while len(self._held) > self.size:
            self._held.popitem(last=False)
        return views


@dataclass(eq=False)
class Submap:
    index: int
    first: int  # its first and last node (processed-scan number)
    last: int
    anchor: int  # the node whose frame it is drawn in
    anchor_pose: np.ndarray  # that node's pose when the submap was drawn: the grid's frame
    centre: np.ndarray  # the mean position of its scans, in the grid's frame (2,)
    scans: list  # its scans (sensor, endpoints, hit), base frame
    poses: np.ndarray  # their poses when it was drawn, float64 (k, 3)
    searchable: bool  # whether it holds an occupied cell to search against
    seen: np.ndarray  # bool (h, w): coarse cells its scans observed (row y, column x)
    seen_origin: np.ndarray  # the world (x, y) of seen's cell (0, 0) lower-left corner
    seen_resolution: float
    views: SubmapViews

    @property
    def maps(self) -> MapSet:
        """Its map at the filter's cell size (one map)."""
        return self.views.get(self)[0]

    @property
    def search(self) -> FastCorrelativeMatcher | None:
        """The branch-and-bound matcher over its search grid (None where it holds no occupied cell)."""
        return self.views.get(self)[1]

    def coverage(self, pose: np.ndarray, pts: np.ndarray) -> float:
        """The share of endpoints ``pts`` (base frame) at ``pose`` (the grid's frame) that fall in cells
        the submap observed."""
        c, s = np.cos(pose[2]), np.sin(pose[2])
        ix = np.floor((pose[0] + c * pts[:, 0] - s * pts[:, 1] - self.seen_origin[0]) / self.seen_resolution)
        iy = np.floor((pose[1] + s * pts[:, 0] + c * pts[:, 1] - self.seen_origin[1]) / self.seen_resolution)
        ix, iy = ix.astype(np.int64), iy.astype(np.int64)
        h, w = self.seen.shape
        inside = (ix >= 0) & (iy >= 0) & (ix < w) & (iy < h)
        return float(self.seen[iy[inside], ix[inside]].sum() / max(len(pts), 1))


def draw_submap(index: int, nodes: np.ndarray, scans: list, poses: np.ndarray, mc: MapConfig,
                search_resolution: float, search_sigma: float, search_radius: float, depth: int,
                views: SubmapViews | None = None) -> Submap:
    """The submap of ``nodes`` (consecutive node numbers), their ``scans`` ((sensor, endpoints, hit),
    base frame) at ``poses`` (float64 (k, 3)); anchored at the middle node (the shortest lever to
    every scan of it). ``views``: the cache its maps are held in (None: one of its own)."""
    views = views or SubmapViews(mc, search_resolution, search_sigma, search_radius, depth, size=1)
    poses = np.array(poses, dtype=np.float64)
    mid = len(nodes) // 2
    s = Submap(index, int(nodes[0]), int(nodes[-1]), int(nodes[mid]), poses[mid].copy(), poses[:, :2].mean(axis=0),
               list(scans), poses, False, np.zeros((0, 0), bool), np.zeros(2), search_resolution, views)
    maps, search = views.get(s)
    s.searchable = search is not None
    s.seen, s.seen_origin = _seen_grid(maps, search_resolution)
    return s


def _seen_grid(maps: MapSet, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Coarse cells (``resolution``) holding a fine cell that any scan observed, and the grid's origin."""
    lo, origin = maps.dense(0, 0)
    hits = maps.dense(0, 3)[0]
    ys, xs = np.nonzero((np.abs(lo) > 1e-6) | (hits > 0))
    if ys.size == 0:
        return np.zeros((0, 0), bool), np.zeros(2)
    cx = np.floor((origin[0] + (xs + 0.5) * maps.resolution) / resolution).astype(np.int64)
    cy = np.floor((origin[1] + (ys + 0.5) * maps.resolution) / resolution).astype(np.int64)
    x0, y0 = cx.min(), cy.min()
    seen = np.zeros((cy.max() - y0 + 1, cx.max() - x0 + 1), dtype=bool)
    seen[cy - y0, cx - x0] = True
    return seen, np.array([x0 * resolution, y0 * resolution])


def _search_grid(maps: MapSet, mc: MapConfig, centre: np.ndarray, resolution: float, sigma: float,
                 radius: float, depth: int) -> FastCorrelativeMatcher | None:
    """The branch-and-bound matcher over the submap's occupied cells within ``radius`` of ``centre``,
    each marking the coarse cell (``resolution``) it falls in."""
    lo, origin = maps.dense(0, 0)
    ys, xs = np.nonzero(lo > mc.occupied_logodds)
    if ys.size == 0:
        return None
    wx = origin[0] + (xs + 0.5) * mc.resolution
    wy = origin[1] + (ys + 0.5) * mc.resolution
    near = np.hypot(wx - centre[0], wy - centre[1]) <= radius
    if not near.any():
        return None
    pad = int(np.ceil(3.0 * sigma / resolution)) + 1  # the blur's reach
    cx = np.floor(wx[near] / resolution).astype(np.int64)
    cy = np.floor(wy[near] / resolution).astype(np.int64)
    x0, y0 = cx.min() - pad, cy.min() - pad
    grid = np.zeros((cy.max() - y0 + pad + 1, cx.max() - x0 + pad + 1), dtype=bool)
    grid[cy - y0, cx - x0] = True
    return FastCorrelativeMatcher.from_occupancy(grid, np.array([x0 * resolution, y0 * resolution]), resolution,
                                                 sigma=sigma, depth=depth, dtype=np.float32)
