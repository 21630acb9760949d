"""Measuring a map like a person with a ruler, but repeatably: the distance between two edges.

Given two points, the *from edge* is the first obstacle face met walking from ``p_from`` towards
``p_to`` (and on past it, to the map border), the *to edge* the first met walking from ``p_to``
back towards ``p_from``. So: put both points in the free space of a room or aisle to measure its
inner width (each walk finds the wall beyond the other point), or on either side of an object to
measure its length (each walk finds the object's near face).

Locating a face. The occupancy profile along the walk is read with bilinear interpolation between
cell centres; the face is where the profile first rises to ``threshold`` (0.5), interpolated
linearly between samples (step 1/8 cell). Unknown cells (and the world off the map) count as
``unknown``: 0 (the default) sees through them, so faces are occupied cells; 1 ends the free space
at them, for faces a map leaves partly unknown (a wire mesh that beams often pass).

Between a free and an occupied cell the crossing is their shared boundary. A map cell is occupied
when beams *end* in it, so the surface lies somewhere inside the first occupied cell; the default
convention ``face="centre"`` puts the edge half a cell past the crossing (the centre of that cell,
unbiased), ``face="boundary"`` keeps the crossing.

The walk is repeated on parallel lines across a band ``band`` cells wide (every half cell: band 3
means lines from one cell left of the line to one cell right of it), and the face is the line drawn
through their edges (robustly: a Theil–Sen line, then least squares over the edges within a cell
of it), read where the measuring line crosses it. A hole in a mesh face or a stray occupied cell on
a minority of the lines does not move the result. In a trinary map (the map_server form) a face
square to the line is only known to within its cell: each face is then off by up to half a cell.
Below a cell come faces at an angle to the grid seen across a wide band, and maps whose occupancy
is a probability.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import CoopslamError
from ..mapping.image import MapImage

__all__ = ["MAX_BAND", "MeasureError", "LineMeasurement", "measure_line", "edge_distance", "sample_occupancy"]

STEPS_PER_CELL = 8
MAX_BAND = 200.0  # cells: a band wider than this is not a line any more (and its samples grow with it)


class MeasureError(CoopslamError):
    """A measurement that cannot be made: a point inside an obstacle, no edge along the line."""


@dataclass(frozen=True)
class LineMeasurement:
    """The distance between the two edges found (metres) and where they are (world x, y)."""

    length: float
    p_from: tuple[float, float]
    p_to: tuple[float, float]
    edge_from: tuple[float, float]  # the first face met from p_from
    edge_to: tuple[float, float]  # the first face met from p_to

    def as_dict(self) -> dict:
        return {
            "length": self.length,
            "from": list(self.p_from),
            "to": list(self.p_to),
            "edge_from": list(self.edge_from),
            "edge_to": list(self.edge_to),
        }


def sample_occupancy(m: MapImage, x, y, unknown: float = 0.0) -> np.ndarray:
    """Occupancy at world points, bilinear between cell centres; unknown and off-map cells → ``unknown``."""
    c, r = m.world_to_cell(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    gx, gy = c - 0.5, r - 0.5
    i0, j0 = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - i0, gy - j0
    occ = m.occupancy
    h, w = occ.shape

    def at(i, j):
        inside = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        v = np.full(i.shape, unknown, dtype=np.float64)
        val = occ[np.clip(j, 0, h - 1), np.clip(i, 0, w - 1)]
        ok = inside & np.isfinite(val)
        v[ok] = val[ok]
        return v

    return (
        at(i0, j0) * (1 - fx) * (1 - fy)
        + at(i0 + 1, j0) * fx * (1 - fy)
        + at(i0, j0 + 1) * (1 - fx) * fy
        + at(i0 + 1, j0 + 1) * fx * fy
    )


def _reach(m: MapImage, p: np.ndarray, u: np.ndarray) -> float:
    """Distance from p along unit u to where it leaves the map (0 when it is outside and going away)."""
    h, w = m.shape
    lo = np.array(m.origin[:2])
    hi = lo + m.resolution * np.array([w, h])
    t_far = np.inf
    for k in range(2):
        if abs(u[k]) < 1e-12:
            continue
        t = ((hi[k] if u[k] > 0 else lo[k]) - p[k]) / u[k]
        t_far = min(t_far, t)
    return max(float(t_far), 0.0)


def edge_distance(
    m: MapImage,
    origin,
    direction,
    *,
    threshold: float = 0.5,
    unknown: float = 0.0,
    band: float = 3.0,
    face: Literal["centre", "boundary"] = "centre",
) -> float:
    """Distance from ``origin`` along ``direction`` to the first face (see the module); NaN when no
    line of the band meets one. MeasureError when ``origin`` itself lies in an obstacle."""
    p = np.asarray(origin, dtype=np.float64).reshape(2)
    d = np.asarray(direction, dtype=np.float64).reshape(2)
    u = d / np.hypot(*d)
    res = m.resolution
    if sample_occupancy(m, p[:1], p[1:], unknown)[0] >= threshold:
        raise MeasureError(f"({p[0]:.3f}, {p[1]:.3f}) lies in an obstacle of the map")
    step = res / STEPS_PER_CELL
    half = max(int(round(band - 1)), 0)  # half-cell offsets each side
    offsets = 0.5 * res * np.arange(-half, half + 1)
    normal = np.array([-u[1], u[0]])
    reach = max(_reach(m, p + o * normal, u) for o in offsets)
    s = np.arange(0.0, reach + step, step)
    starts = p + offsets[:, None] * normal  # (L, 2)
    xs = starts[:, 0, None] + s[None, :] * u[0]
    ys = starts[:, 1, None] + s[None, :] * u[1]
    v = sample_occupancy(m, xs, ys, unknown)  # (L, S)
    above = v >= threshold
    edges = np.full(offsets.shape[0], np.nan)
    for k in range(offsets.shape[0]):
        idx = np.flatnonzero(above[k])
        if idx.size == 0 or idx[0] == 0:
            continue  # nothing met, or this line starts inside an obstacle
        i = idx[0]
        v0, v1 = v[k, i - 1], v[k, i]
        edges[k] = s[i - 1] + (threshold - v0) / (v1 - v0) * step
    ok = np.isfinite(edges)
    if ok.sum() * 2 <= offsets.shape[0]:
        return float("nan")
    e = _face_line(offsets[ok], edges[ok], res)
    return e + 0.5 * res if face == "centre" else e


def _face_line(offsets: np.ndarray, edges: np.ndarray, res: float) -> float:
    """The face's line through the edges (distance along the walk vs offset across it) at offset 0:
    a Theil–Sen line, then least squares over the edges within a cell of it."""
    if offsets.shape[0] < 2:
        return float(edges[0])
    i, j = np.triu_indices(offsets.shape[0], 1)
    slope = float(np.median((edges[j] - edges[i]) / (offsets[j] - offsets[i])))
    icpt = float(np.median(edges - slope * offsets))
    keep = np.abs(edges - (icpt + slope * offsets)) <= res
    o, e = offsets[keep], edges[keep]
    if o.shape[0] == 0:
        return icpt
    if np.ptp(o) <= 0:
        return float(np.mean(e))
    slope, icpt = np.polyfit(o, e, 1)
    return float(icpt)


def _check_settings(threshold: float, band: float) -> None:
    if not 0.0 < threshold <= 1.0:  # NaN fails too
        raise MeasureError(f"threshold must be above 0 and at most 1, got {threshold}")
    if not 1.0 <= band <= MAX_BAND:
        raise MeasureError(f"band must be 1 to {MAX_BAND:g} cells, got {band}")


def _check_point(m: MapImage, p: np.ndarray) -> None:
    """A point the walks can start from: finite, and at most the map's diagonal off it (a walk from
    farther would sample the empty world off the map by the million)."""
    if not np.isfinite(p).all():
        raise MeasureError(f"point ({p[0]}, {p[1]}) is not finite")
    if not (np.isfinite(m.resolution) and m.resolution > 0):
        raise MeasureError(f"map resolution {m.resolution} is not a positive number")
    h, w = m.shape
    lo = np.array(m.origin[:2], dtype=np.float64)
    hi = lo + m.resolution * np.array([w, h])
    off = np.hypot(*np.maximum(np.maximum(lo - p, p - hi), 0.0))
    if off > np.hypot(*(hi - lo)):
        raise MeasureError(f"({p[0]:.6g}, {p[1]:.6g}) lies {off:.6g} m off the map, which spans "
                           f"({lo[0]:.3f}, {lo[1]:.3f}) to ({hi[0]:.3f}, {hi[1]:.3f})")


def measure_line(
    m: MapImage,
    p_from,
    p_to,
    *,
    threshold: float = 0.5,
    unknown: float = 0.0,
    band: float = 3.0,
    face: Literal["centre", "boundary"] = "centre",
) -> LineMeasurement:
    """Distance between the first face met from ``p_from`` towards ``p_to`` and the first met from
    ``p_to`` back towards ``p_from`` (see the module). MeasureError when either cannot be found."""
    a = np.asarray(p_from, dtype=np.float64).reshape(2)
    b = np.asarray(p_to, dtype=np.float64).reshape(2)
    _check_settings(threshold, band)
    for p in (a, b):
        _check_point(m, p)
    if np.hypot(*(b - a)) < 1e-9:
        raise MeasureError("the two points of a measurement must differ")
    u = (b - a) / np.hypot(*(b - a))
    kw = dict(threshold=threshold, unknown=unknown, band=band, face=face)
    s1 = edge_distance(m, a, u, **kw)
    s2 = edge_distance(m, b, -u, **kw)
    for s, p, q in ((s1, a, b), (s2, b, a)):
        if not np.isfinite(s):
            raise MeasureError(f"no edge in the map from ({p[0]:.3f}, {p[1]:.3f}) towards ({q[0]:.3f}, {q[1]:.3f})")
    e1, e2 = a + s1 * u, b - s2 * u
    return LineMeasurement(
        length=float(abs(np.dot(e1 - e2, u))),
        p_from=(float(a[0]), float(a[1])),
        p_to=(float(b[0]), float(b[1])),
        edge_from=(float(e1[0]), float(e1[1])),
        edge_to=(float(e2[0]), float(e2[1])),
    )
