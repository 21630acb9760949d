"""Lines fitted on a wall that straddles a cell boundary (matcher.line_window).

A wall on the boundary between two rows of cells fills both rows; their hit means lie about one noise
sigma either side of it. The k nearest means then often take three of one row and two of the other,
and the fitted line tilts. Range noise spills hits into the neighbouring rows of a wall in mid-cell
too. The hit-weighted fit over a window of cells runs along the wall in both cases.
"""

from __future__ import annotations

import numpy as np

from coopslam.kernels.correspond import correspondences
from coopslam.mapping.grid import MapSet

RES = 0.05


def _wall_map(wall_y: float, sigma: float = 0.02, seed: int = 0) -> MapSet:
    """A straight wall along x at ``wall_y``, scanned from below by a robot driving along it."""
    rng = np.random.default_rng(seed)
    maps = MapSet(1, RES, 16)
    sensor = np.zeros(2)
    angles = np.deg2rad(np.linspace(30.0, 150.0, 241))
    for x in np.arange(-2.0, 2.01, 0.25):
        pose = np.array([x, wall_y - 1.0, 0.0])
        r = 1.0 / np.sin(angles) + rng.normal(0.0, sigma, angles.size)
        pts = np.ascontiguousarray(np.column_stack((r * np.cos(angles), r * np.sin(angles))))
        hit = np.ones(len(pts), dtype=bool)
        maps.prepare(pose[None, :], sensor, pts)
        maps.insert(0, pose, sensor, pts, hit, 0.85, -0.4, -2.0, 3.5)
    return maps


def _tilts_deg(maps: MapSet, wall_y: float, k: int, window: int) -> np.ndarray:
    q = np.ascontiguousarray(np.column_stack((np.linspace(-1.5, 1.5, 121), np.full(121, wall_y))))
    count, a, b = correspondences(maps.tables[0], maps.data, maps.geom, q, 2, 0.0, k, window)
    ok = count >= 3
    assert ok.sum() > 80  # mostly fitted lines, not fallbacks
    d = b[ok] - a[ok]
    return np.rad2deg(np.abs(np.arctan2(d[:, 1], d[:, 0])))


def test_a_wall_on_a_cell_boundary_gives_level_lines_with_a_window():
    # origin of the grid: cell boundaries at multiples of 5 cm, so y = 0 is a boundary
    maps = _wall_map(0.0)
    nearest = _tilts_deg(maps, 0.0, 5, 0)
    window = _tilts_deg(maps, 0.0, 5, 2)
    tilt = lambda v: np.minimum(v, 180.0 - v)  # noqa: E731 (a segment's direction has no sign)
    assert tilt(nearest).max() > 3.0  # the five nearest means tilt the line
    assert tilt(window).max() < 0.5 * tilt(nearest).max()
    assert np.median(tilt(window)) < 1.0


def test_a_wall_in_mid_cell_is_also_more_level_with_a_window():
    # mid-cell: range noise (2 cm on 5 cm cells) still spills hits into the neighbouring rows
    maps = _wall_map(0.025)
    tilt = lambda v: np.minimum(v, 180.0 - v)  # noqa: E731
    nearest = tilt(_tilts_deg(maps, 0.025, 5, 0))
    window = tilt(_tilts_deg(maps, 0.025, 5, 2))
    assert window.max() < 0.5 * nearest.max() and np.median(window) < 0.5 * np.median(nearest)
