"""Per-particle occupancy maps that share copy-on-write tiles.

A :class:`MapSet` holds N maps (one per particle). Cells live in fixed-size tiles kept in one pool; each
map is a table of tile ids. Resampling copies tables (references), and a map's first write to a tile it
shares copies that one tile (see :func:`coopslam.kernels.grid.insert_scan`). Memory therefore grows with
the area mapped plus the tiles particles changed since they last shared an ancestor, not with
particles × area. Cell contents: log-odds occupancy, the mean offset of the endpoints that hit the cell
from its centre (sub-cell accuracy for matching), and the hit count. A map drawn by :meth:`MapSet.count`
instead (GMapping's hit/visit counting) holds the visit count where the others hold the log-odds.

Every allocation is first estimated (:func:`check_memory`): a map that would not fit in the machine's
memory (a corrupted pose kilometres away, a cell of a tenth of a millimetre) is refused with the size
it asked for, before the allocation, rather than ending in an out-of-memory kill.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from ..errors import ResourceError
from ..kernels.grid import CHANNELS, count_scan, insert_scan, scan_tiles_bbox

__all__ = ["MapSet", "check_memory", "memory_limit"]

# a dense image of the map: the channel read out (and its copy in cell order), then the probabilities
# (float64) and the masks made from it (coopslam.mapping.render.map_image)
DENSE_BYTES_PER_CELL = 24


@functools.cache
def memory_limit() -> int | None:
    """The memory this process may use, bytes: the machine's physical memory, or its container's
    (cgroup v2) limit when lower; None where the platform tells neither."""
    limit = None
    try:
        limit = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        pass
    try:
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text.isdigit():
            limit = int(text) if limit is None else min(limit, int(text))
    except OSError:
        pass
    return limit


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def check_memory(nbytes: float, what: str) -> None:
    """ResourceError when ``nbytes`` (what a map is about to hold, all of it) exceed :func:`memory_limit`."""
    limit = memory_limit()
    if limit is not None and nbytes > limit:
        raise ResourceError(f"the map would need {_size(nbytes)} for {what}, more than the {_size(limit)} of memory "
                            "here: a pose far off (a corrupted odometry line?) or too fine a resolution")


class MapSet:
    """N maps of one geometry: resolution (m/cell) and tile_size (cells, a power of two)."""

    def __init__(self, n_maps: int, resolution: float, tile_size: int = 16, capacity: int = 64, margin_tiles: int = 4):
        if tile_size <= 0 or tile_size & (tile_size - 1):
            raise ValueError("tile_size must be a power of two")
        self.n_maps = int(n_maps)
        self.tile_size = int(tile_size)
        self.shift = int(tile_size).bit_length() - 1
        self.resolution = float(resolution)
        self.margin = int(margin_tiles)
        self.geom = np.array([0.0, 0.0, self.resolution, float(self.shift)])
        self.tables = np.full((self.n_maps, 0, 0), -1, dtype=np.int32)
        self._empty = True
        t = self.tile_size
        self.data = np.zeros((capacity, t, t, CHANNELS), dtype=np.float32)
        self.stamp = np.zeros((capacity, t, t), dtype=np.int32)
        self.refcount = np.zeros(capacity, dtype=np.int32)
        self.free_ids = np.arange(capacity - 1, -1, -1, dtype=np.int32)
        self.n_free = np.array([capacity], dtype=np.int64)
        self.marker = 0
        self.peak_tiles = 0

    # -- geometry ---------------------------------------------------------------------------------
    @property
    def capacity(self) -> int:
        return int(self.data.shape[0])

    @property
    def live_tiles(self) -> int:
        return self.capacity - int(self.n_free[0])

    @property
    def tile_bytes(self) -> int:
        return self.data[0].nbytes + self.stamp[0].nbytes

    def ensure_covers(self, ix_lo: int, iy_lo: int, ix_hi: int, iy_hi: int) -> None:
        """Grow every table (and move the origin by whole tiles) so cells [lo, hi] are inside."""
        s, t = self.shift, self.tile_size
        if self._empty:
            tx0 = (ix_lo >> s) - self.margin
            ty0 = (iy_lo >> s) - self.margin
            self.geom[0] += tx0 * t * self.resolution
            self.geom[1] += ty0 * t * self.resolution
            nx = (ix_hi >> s) - tx0 + 1 + self.margin
            ny = (iy_hi >> s) - ty0 + 1 + self.margin
            self._check_tables(ny, nx)
            self.tables = np.full((self.n_maps, ny, nx), -1, dtype=np.int32)
            self._empty = False
            return
        ny, nx = self.tables.shape[1:]
        add_left = max(0, -(ix_lo >> s))
        add_bottom = max(0, -(iy_lo >> s))
        add_right = max(0, (ix_hi >> s) - nx + 1)
        add_top = max(0, (iy_hi >> s) - ny + 1)
        if not (add_left or add_bottom or add_right or add_top):
            return
        # grow by at least the margin, and geometrically, so growth is amortized
        grow = lambda a, n: 0 if a == 0 else max(a + self.margin, n // 2)  # noqa: E731
        add_left, add_right = grow(add_left, nx), grow(add_right, nx)
        add_bottom, add_top = grow(add_bottom, ny), grow(add_top, ny)
        self._check_tables(ny + add_bottom + add_top, nx + add_left + add_right)
        new = np.full((self.n_maps, ny + add_bottom + add_top, nx + add_left + add_right), -1, dtype=np.int32)
        new[:, add_bottom : add_bottom + ny, add_left : add_left + nx] = self.tables
        self.tables = new
        self.geom[0] -= add_left * t * self.resolution
        self.geom[1] -= add_bottom * t * self.resolution

    def _check_tables(self, ny: int, nx: int) -> None:
        """Tables of ny x nx tiles for every map fit, beside the tables and tiles held now."""
        side = self.tile_size * self.resolution
        need = self.n_maps * ny * nx * np.dtype(np.int32).itemsize + self.tables.nbytes + self._pool_bytes()
        check_memory(need, f"the tile tables of {self.n_maps} maps of {ny} x {nx} tiles ({ny * side:.6g} x "
                           f"{nx * side:.6g} m at {self.resolution:g} m cells)")

    def _pool_bytes(self) -> int:
        return self.data.nbytes + self.stamp.nbytes + self.refcount.nbytes + self.free_ids.nbytes

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        return np.floor((np.asarray(xy) - self.geom[:2]) / self.resolution).astype(np.int64)

    # -- tiles ------------------------------------------------------------------------------------
    def _reserve(self, n_tiles: int) -> None:
        if self.n_free[0] >= n_tiles:
            return
        old = self.capacity
        new_cap = max(2 * old, old + n_tiles - int(self.n_free[0]) + 64)
        t = self.tile_size
        check_memory(self._pool_bytes() + new_cap * (self.tile_bytes + 8) + self.tables.nbytes,
                     f"a pool of {new_cap} tiles of {t} x {t} cells at {self.resolution:g} m")
        # copy the tiles up to the last one in use only: the rest of the old pool is free (a tile is
        # cleared or copied over when it is handed out), and copying it would make all of it resident
        live = np.flatnonzero(self.refcount[:old])
        used = int(live[-1]) + 1 if live.size else 0
        data = np.zeros((new_cap, t, t, CHANNELS), dtype=np.float32)
        data[:used] = self.data[:used]
        stamp = np.zeros((new_cap, t, t), dtype=np.int32)
        stamp[:used] = self.stamp[:used]
        refcount = np.zeros(new_cap, dtype=np.int32)
        refcount[:old] = self.refcount
        self.data, self.stamp, self.refcount = data, stamp, refcount
        nf = int(self.n_free[0])
        free = np.empty(new_cap, dtype=np.int32)
        free[: new_cap - old] = np.arange(new_cap - 1, old - 1, -1, dtype=np.int32)
        free[new_cap - old : new_cap - old + nf] = self.free_ids[:nf]
        self.free_ids = free
        self.n_free[0] = nf + new_cap - old

    def _tiles_bound(self, pose: np.ndarray, sensor: np.ndarray, pts: np.ndarray) -> int:
        """An upper bound on the tiles one scan can touch: each ray crosses at most
        2 * length / tile_length + 2 tiles, and every ray lies in the tiles of the scan's bounding box
        (the tighter of the two for a scan of many beams)."""
        lengths = np.hypot(pts[:, 0] - sensor[0], pts[:, 1] - sensor[1])
        tile_len = self.tile_size * self.resolution
        rays = int(np.sum(2.0 * lengths / tile_len + 3.0)) + 4
        lo_x, lo_y, hi_x, hi_y = scan_tiles_bbox(self.geom, np.asarray(pose, dtype=np.float64).reshape(1, 3), sensor, pts)
        s = self.shift
        box = ((hi_x >> s) - (lo_x >> s) + 1) * ((hi_y >> s) - (lo_y >> s) + 1)
        return min(rays, box)

    def prepare(self, poses: np.ndarray, sensor: np.ndarray, pts: np.ndarray) -> None:
        """Make the tables cover one scan seen from each pose (float64 (N, 3))."""
        lo_x, lo_y, hi_x, hi_y = scan_tiles_bbox(self.geom, np.ascontiguousarray(poses, dtype=np.float64), sensor, pts)
        self.ensure_covers(lo_x, lo_y, hi_x, hi_y)

    def insert(self, k: int, pose: np.ndarray, sensor: np.ndarray, pts: np.ndarray, hit: np.ndarray,
               l_occ: float, l_free: float, l_min: float, l_max: float, margin: float = 0.0,
               free_space: bool = True) -> int:
        """Insert a scan (endpoints in the base frame) into map k at ``pose``; call :meth:`prepare` first.
        ``margin``: hit beams clear free space only up to this many metres short of their endpoints;
        ``free_space`` False: only the hits are written, no free space."""
        self._reserve(self._tiles_bound(pose, sensor, pts))
        self.marker += 1
        n = insert_scan(self.tables[k], self.data, self.stamp, self.refcount, self.free_ids, self.n_free, self.geom,
                        np.asarray(pose, dtype=np.float64), sensor, pts, hit, np.int32(self.marker),
                        l_occ, l_free, l_min, l_max, float(margin), bool(free_space))
        if n < 0:  # cannot happen: the reserve bounds the tiles a scan touches
            raise RuntimeError("tile pool exhausted during insertion")
        self.peak_tiles = max(self.peak_tiles, self.live_tiles)
        return n

    def count(self, k: int, pose: np.ndarray, sensor: np.ndarray, pts: np.ndarray, hit: np.ndarray) -> int:
        """Count a scan into map k at ``pose``, GMapping's way (:func:`~coopslam.kernels.grid.count_scan`:
        channel 0 visits, channel 3 hits); call :meth:`prepare` first. A map is either counted or
        inserted into, never both."""
        self._reserve(self._tiles_bound(pose, sensor, pts))
        n = count_scan(self.tables[k], self.data, self.stamp, self.refcount, self.free_ids, self.n_free, self.geom,
                       np.asarray(pose, dtype=np.float64), sensor, pts, hit)
        if n < 0:  # cannot happen: the reserve bounds the tiles a scan touches
            raise RuntimeError("tile pool exhausted during counting")
        self.peak_tiles = max(self.peak_tiles, self.live_tiles)
        return n

    def resample(self, parents: np.ndarray) -> None:
        """Map k becomes a copy (sharing every tile) of old map ``parents[k]``; unreferenced tiles are freed."""
        parents = np.asarray(parents, dtype=np.int64)
        if parents.shape != (self.n_maps,):
            raise ValueError("need one parent per map")
        self.tables = np.ascontiguousarray(self.tables[parents])
        self._recount()

    def _recount(self) -> None:
        ids = self.tables[self.tables >= 0]
        self.refcount = np.bincount(ids, minlength=self.capacity).astype(np.int32)
        free = np.flatnonzero(self.refcount == 0)[::-1].astype(np.int32)
        self.free_ids = np.empty(self.capacity, dtype=np.int32)
        self.free_ids[: free.size] = free
        self.n_free[0] = free.size

    # -- reading ----------------------------------------------------------------------------------
    def dense(self, k: int, channel: int = 0) -> tuple[np.ndarray, tuple[float, float]]:
        """Map k's channel (0 log-odds or visits, 1/2 mean offsets, 3 hits) as a dense float32 (H, W) array cropped to
        the written tiles (row 0 = min y), and the world (x, y) of its lower-left corner."""
        table = self.tables[k]
        t = self.tile_size
        if table.size == 0 or (table < 0).all():
            return np.zeros((0, 0), np.float32), (float(self.geom[0]), float(self.geom[1]))
        rows = np.flatnonzero((table >= 0).any(axis=1))
        cols = np.flatnonzero((table >= 0).any(axis=0))
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        cells = (r1 - r0) * (c1 - c0) * t * t
        check_memory(cells * DENSE_BYTES_PER_CELL + self.memory_bytes(),
                     f"an image of {(r1 - r0) * t} x {(c1 - c0) * t} cells at {self.resolution:g} m")
        sub = table[r0:r1, c0:c1]
        ok = sub >= 0
        blocks = self.data[sub[ok], :, :, channel]  # (n, T, T)
        tmp = np.zeros((sub.shape[0], sub.shape[1], t, t), dtype=np.float32)
        tmp[ok] = blocks
        out = tmp.transpose(0, 2, 1, 3).reshape(sub.shape[0] * t, sub.shape[1] * t)
        origin = (float(self.geom[0] + c0 * t * self.resolution), float(self.geom[1] + r0 * t * self.resolution))
        return out, origin

    def memory_bytes(self) -> int:
        """Bytes held by live tiles plus the tables."""
        return self.live_tiles * self.tile_bytes + self.tables.nbytes
