"""A route through corner points, smoothed into lines and circular arcs, sampled in time.

Each corner is rounded by an arc of ``turn_radius`` (smaller where the legs are short); a corner
sharper than 150° is a stop and a turn on the spot. The robot drives at constant speed; a turn on
the spot takes as long as an arc of ``turn_radius`` through the same angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..se2 import wrap_angle
from .world import World

__all__ = ["Route", "smooth_route", "route_clearance"]

SPIN_ABOVE = np.deg2rad(150.0)


@dataclass(frozen=True)
class _Piece:
    """A line (radius 0, spin False), an arc (centre, radius, sign) or a spin on the spot."""

    start: np.ndarray  # (x, y)
    heading: float  # at the start
    length: float  # of travel (for a spin: radius × |angle|, the time it takes)
    turn: float  # signed heading change over the piece
    centre: np.ndarray | None = None
    radius: float = 0.0
    spin: bool = False

    def at(self, f: np.ndarray) -> np.ndarray:
        """Poses (m, 3) at fractions f (m,) of the piece."""
        h = self.heading + f * self.turn
        if self.spin or self.centre is None:
            d = 0.0 if self.spin else self.length
            x = self.start[0] + f * d * np.cos(self.heading)
            y = self.start[1] + f * d * np.sin(self.heading)
        else:
            s = np.sign(self.turn)
            x = self.centre[0] + s * self.radius * np.sin(h)
            y = self.centre[1] - s * self.radius * np.cos(h)
        return np.column_stack((x, y, wrap_angle(h)))


@dataclass(frozen=True)
class Route:
    """A smoothed route; ``length`` counts turns on the spot by their time (see the module)."""

    pieces: tuple[_Piece, ...]

    @property
    def length(self) -> float:
        return float(sum(p.length for p in self.pieces))

    @property
    def distance(self) -> float:
        """Metres actually driven (turns on the spot excluded)."""
        return float(sum(p.length for p in self.pieces if not p.spin))

    def poses(self, s) -> np.ndarray:
        """Poses (m, 3) at route positions s (m,), metres from the start, clipped to the route."""
        s = np.clip(np.asarray(s, dtype=np.float64).reshape(-1), 0.0, self.length)
        ends = np.cumsum([p.length for p in self.pieces])
        idx = np.minimum(np.searchsorted(ends, s, side="left"), len(self.pieces) - 1)
        out = np.empty((s.shape[0], 3))
        for i in np.unique(idx):
            m = idx == i
            piece = self.pieces[i]
            start = ends[i] - piece.length
            f = (s[m] - start) / piece.length if piece.length > 0 else np.ones(int(m.sum()))
            out[m] = piece.at(np.clip(f, 0.0, 1.0))
        return out

    def sample(self, speed: float, rate_hz: float) -> np.ndarray:
        """Poses (n, 3) at ``rate_hz`` while driving at ``speed``, from the start to the end."""
        step = speed / rate_hz
        n = int(np.floor(self.length / step + 1e-9)) + 1
        return self.poses(np.arange(n) * step)


def smooth_route(points, turn_radius: float) -> Route:
    """Round the corners of the polyline ``points`` (k, 2) with arcs (see the module)."""
    p = np.asarray(points, dtype=np.float64)
    keep = np.concatenate(([True], np.hypot(*np.diff(p, axis=0).T) > 1e-9))
    p = p[keep]
    if p.shape[0] < 2:
        raise ValueError("a route needs two distinct points")
    leg = np.diff(p, axis=0)
    leg_len = np.hypot(leg[:, 0], leg[:, 1])
    heading = np.arctan2(leg[:, 1], leg[:, 0])
    turn = wrap_angle(np.diff(heading))
    # Tangent length of each corner's arc, at most half of each adjacent leg (all of an end leg).
    tang = np.zeros(len(turn))
    for i, phi in enumerate(turn):
        if abs(phi) < 1e-9 or abs(phi) > SPIN_ABOVE:
            continue
        room_in = leg_len[i] * (1.0 if i == 0 else 0.5)
        room_out = leg_len[i + 1] * (1.0 if i == len(turn) - 1 else 0.5)
        tang[i] = min(turn_radius * np.tan(abs(phi) / 2), room_in, room_out)
    pieces: list[_Piece] = []
    cur = p[0]
    for i in range(len(leg)):
        u = leg[i] / leg_len[i]
        end = p[i + 1] - (tang[i] * u if i < len(turn) else 0.0)
        d = float(np.hypot(*(end - cur)))
        if d > 1e-12:
            pieces.append(_Piece(cur.copy(), float(heading[i]), d, 0.0))
        if i == len(turn):
            break
        phi = float(turn[i])
        if abs(phi) > SPIN_ABOVE:
            pieces.append(_Piece(end.copy(), float(heading[i]), turn_radius * abs(phi), phi, spin=True))
            cur = end
        elif tang[i] > 0:
            r = tang[i] / np.tan(abs(phi) / 2)
            s = np.sign(phi)
            centre = end + s * r * np.array([-np.sin(heading[i]), np.cos(heading[i])])
            pieces.append(_Piece(end.copy(), float(heading[i]), r * abs(phi), phi, centre, float(r)))
            cur = p[i + 1] + tang[i] * leg[i + 1] / leg_len[i + 1]
        else:
            cur = end
    return Route(tuple(pieces))


def route_clearance(
    world: World, poses: np.ndarray, robot_length: float, robot_width: float, n_rays: int = 720
) -> tuple[float, int]:
    """Smallest gap between a rectangular robot (centred on each pose, long side along its heading)
    and the static world, over ``poses`` (n, 3); returns (gap in metres, index of the pose).

    Rays from the robot centre against solid surfaces: exact for walls the robot's sides face, within
    a few millimetres for anything else at these scales."""
    a, b = robot_length / 2, robot_width / 2
    rel = -np.pi + (2 * np.pi / n_rays) * np.arange(n_rays)
    with np.errstate(divide="ignore"):
        extent = np.minimum(a / np.abs(np.cos(rel)), b / np.abs(np.sin(rel)))
    reach = float(np.hypot(a, b)) + 1.0
    best, where = np.inf, -1
    for i, pose in enumerate(np.asarray(poses, dtype=np.float64)):
        hits = world.cast_scan(pose[:2], pose[2] - np.pi, 2 * np.pi / n_rays, n_rays, reach)
        gap = float(np.min(hits.ranges - extent))
        if gap < best:
            best, where = gap, i
    return best, where
