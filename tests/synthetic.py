"""A tiny synthetic 2D world for the core's tests: line segments, a NumPy ray caster and map builders.

The room is L-shaped with a door gap (beams escape through it), a square pillar and a diagonal wall, and
spans negative coordinates: x in [-3, 3], y in [-2, 2.5] metres.
"""

from __future__ import annotations

import numpy as np

from coopslam.config import MapConfig
from coopslam.mapping.grid import MapSet

# Segments (x0, y0, x1, y1), metres.
ROOM = np.array(
    [
        # outer L, door gap in the bottom wall between x = 0.4 and x = 1.0
        (-3.0, -2.0, 0.4, -2.0),
        (1.0, -2.0, 3.0, -2.0),
        (3.0, -2.0, 3.0, 1.0),
        (3.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 2.5),
        (1.0, 2.5, -3.0, 2.5),
        (-3.0, 2.5, -3.0, -2.0),
        # square pillar
        (-1.6, -0.9, -1.0, -0.9),
        (-1.0, -0.9, -1.0, -0.3),
        (-1.0, -0.3, -1.6, -0.3),
        (-1.6, -0.3, -1.6, -0.9),
        # diagonal wall
        (1.5, -1.3, 2.4, -0.4),
    ],
    dtype=np.float64,
)

SENSOR = np.array([0.12, 0.03])  # laser origin in the robot base frame (m), off the base on purpose
MAP = MapConfig()  # resolution 0.05, tile 16, GMapping log-odds increments
LOGODDS = (MAP.l_occ, MAP.l_free, MAP.l_min, MAP.l_max)
# the twin's dense grids, in the order of the tile pool's channels (coopslam.kernels)
CHANNEL_NAMES = ("logodds", "mean_dx", "mean_dy", "hits")


def cast(origin: np.ndarray, angles: np.ndarray, segments: np.ndarray = ROOM) -> np.ndarray:
    """Range from world point ``origin`` (2,) along world angles (n,) to the nearest segment; inf if none."""
    d = np.column_stack((np.cos(angles), np.sin(angles)))[:, None, :]  # (n, 1, 2)
    p = segments[None, :, :2]  # (1, s, 2)
    e = segments[None, :, 2:] - p  # (1, s, 2)
    w = p - np.asarray(origin, dtype=np.float64)  # (1, s, 2)
    cross = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # noqa: E731
    den = cross(d, e)  # (n, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(w, e) / den  # distance along the beam
        u = cross(w, d) / den  # position along the segment, 0..1
    ok = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0.0) & (u <= 1.0)
    return np.where(ok, t, np.inf).min(axis=1)


def beam_angles(n_beams: int) -> np.ndarray:
    """Beam angles in the laser frame: a full turn, n_beams beams."""
    return -np.pi + (2.0 * np.pi / n_beams) * (np.arange(n_beams) + 0.5)


def scan_at(pose, n_beams: int = 180, max_range: float = 8.0, usable_range: float | None = None,
            sigma: float = 0.0, rng: np.random.Generator | None = None, segments: np.ndarray = ROOM,
            sensor: np.ndarray = SENSOR) -> tuple[np.ndarray, np.ndarray]:
    """A scan from robot pose (x, y, theta): endpoints float64 (m, 2) in the base frame and hit bool (m,).

    Beams beyond ``max_range`` (or hitting nothing) are dropped, unless ``usable_range`` is given: then
    every beam longer than it becomes a free-space-only endpoint at ``usable_range`` (hit False).
    ``sigma``: Gaussian range noise (m), drawn from ``rng``.
    """
    pose = np.asarray(pose, dtype=np.float64)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    origin = pose[:2] + np.array([c * sensor[0] - s * sensor[1], s * sensor[0] + c * sensor[1]])
    a = beam_angles(n_beams)
    r = cast(origin, a + pose[2], segments)
    r[r > max_range] = np.inf
    if sigma > 0.0:
        r = r + sigma * rng.standard_normal(r.shape)
    hit = np.isfinite(r)
    if usable_range is not None:
        hit &= r <= usable_range
        r = np.where(hit, r, usable_range)
    else:
        a, r = a[hit], r[hit]
        hit = hit[hit]
    pts = np.column_stack((sensor[0] + r * np.cos(a), sensor[1] + r * np.sin(a)))
    return pts, hit


def build_maps(poses, scans, n_maps: int = 1, resolution: float = MAP.resolution, tile_size: int = MAP.tile_size,
               logodds=LOGODDS, sensor: np.ndarray = SENSOR) -> MapSet:
    """A MapSet whose every map holds ``scans`` (pairs (pts, hit)) inserted at ``poses`` (k, 3), in order.
    The tables are sized for all scans first, so the origin does not move between insertions."""
    poses = np.asarray(poses, dtype=np.float64)
    maps = MapSet(n_maps, resolution, tile_size)
    for pose, (pts, _) in zip(poses, scans):
        maps.prepare(pose[None, :], sensor, pts)
    for pose, (pts, hit) in zip(poses, scans):
        for k in range(n_maps):
            maps.insert(k, pose, sensor, pts, hit, *logodds)
    return maps


def full_dense(maps: MapSet, k: int) -> dict:
    """Map k over its whole table as the dense float64 grids of :mod:`coopslam.kernels.reference`
    (origin ``maps.geom[:2]``), read straight from the tile pool."""
    table = maps.tables[k]
    t = maps.tile_size
    ny, nx = table.shape
    out = np.zeros((maps.data.shape[-1], ny * t, nx * t))
    for ty in range(ny):
        for tx in range(nx):
            if table[ty, tx] >= 0:
                out[:, ty * t : (ty + 1) * t, tx * t : (tx + 1) * t] = np.moveaxis(maps.data[table[ty, tx]], -1, 0)
    return dict(zip(CHANNEL_NAMES, out))


def empty_dense(maps: MapSet) -> dict:
    """Zero dense grids over the extent of ``maps``' tables (origin ``maps.geom[:2]``)."""
    ny, nx = maps.tables.shape[1:]
    shape = (ny * maps.tile_size, nx * maps.tile_size)
    return {key: np.zeros(shape) for key in CHANNEL_NAMES}


def wall_distance(xy: np.ndarray, segments: np.ndarray = ROOM) -> np.ndarray:
    """Distance from each point (k, 2) to the nearest segment."""
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))[:, None, :]
    p, e = segments[None, :, :2], segments[None, :, 2:] - segments[None, :, :2]
    u = np.clip(np.sum((xy - p) * e, axis=-1) / np.sum(e * e, axis=-1), 0.0, 1.0)
    return np.hypot(*np.moveaxis(xy - (p + u[..., None] * e), -1, 0)).min(axis=1)


def inside_room(xy: np.ndarray) -> np.ndarray:
    """Points (k, 2) in the room's free space (inside the L, outside the pillar)."""
    x, y = np.atleast_2d(xy).T
    in_l = (x > -3) & (x < 3) & (y > -2) & (y < 2.5) & ~((x > 1) & (y > 1))
    in_pillar = (x > -1.6) & (x < -1.0) & (y > -0.9) & (y < -0.3)
    return in_l & ~in_pillar


def free_poses(rng: np.random.Generator, n: int, clearance: float = 0.4) -> np.ndarray:
    """n random robot poses float64 (n, 3) in free space, at least ``clearance`` from every wall."""
    out = []
    while len(out) < n:
        xy = rng.uniform((-3.0, -2.0), (3.0, 2.5), size=(64, 2))
        ok = inside_room(xy) & (wall_distance(xy) > clearance)
        for p in xy[ok]:
            out.append((p[0], p[1], rng.uniform(-np.pi, np.pi)))
    return np.array(out[:n])
