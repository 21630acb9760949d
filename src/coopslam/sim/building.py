"""An office floor for loop closure (see :class:`~coopslam.sim.building_params.BuildingLayoutParams`).

Building frame: the inner faces of the outer walls span x ∈ [0, outer_length], y ∈ [0, outer_width].
The ring corridor runs inside them, ``corridor_width`` wide, round a block of rooms (plan ``ring``)
or two blocks either side of a cross corridor at x = outer_length / 2 (plan ``eight``). Each block is
two rows of rooms back to back; each room opens onto the corridor by a door, open or shut. The outer
walls carry alcoves, pilasters and the mouths of dead-end side corridors. The short corridors have
plain walls: along them a scan sees only the end walls, and down the long ones less and less.

Every wall is a solid segment. The geometry is fixed by the parameters; nothing in it is random.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .building_params import BuildingLayoutParams, BuildingPathParams
from .henhouse import TruthLineSpec
from .world import World, WorldBuilder

__all__ = ["Building", "Feature"]

MARGIN = 0.5  # metres between a feature of the outer wall and a corner, or another feature
DOOR_INSET = 0.4  # metres from a room's partition to its door
# A measuring line is kept only where the walls are plain this far either side of it: more than half
# the band over which `coopslam eval henhouse` finds a wall (0.4 m).
SIDE_CHECK = 0.25

# What each measurement's two edges may be (others in the way drop the line).
_EDGE_KINDS = {
    "corridor_width": {"outer_wall", "block_wall"},
    "building_length": {"outer_wall"},
    "building_width": {"outer_wall"},
}


@dataclass(frozen=True)
class Feature:
    """Something set into or onto a wall, from s0 to s1 metres along it: an ``opening`` (a gap), a
    ``side_corridor`` (a gap with a dead-end corridor behind it), an ``alcove`` (a recess behind the
    wall), a ``pilaster`` (a column standing out of it) or a ``door`` (open: a gap with the leaf
    swung in behind; shut: a recess)."""

    kind: str
    s0: float
    s1: float
    depth: float = 0.0
    open: bool = False


@dataclass(frozen=True)
class _Wall:
    """A straight wall from ``p0`` along unit ``u`` for ``length`` m; ``n``: unit normal towards the
    corridor it faces."""

    p0: np.ndarray
    u: np.ndarray
    n: np.ndarray
    length: float

    def at(self, s: float, d: float = 0.0) -> tuple[float, float]:
        """The point s along the wall and d out of it (towards the corridor; negative: behind it)."""
        p = self.p0 + s * self.u + d * self.n
        return float(p[0]), float(p[1])


def _wall(p0, p1, corridor_side) -> _Wall:
    """The wall from p0 to p1 whose normal points towards ``corridor_side`` (a point in the corridor)."""
    a, b = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    length = float(np.hypot(*(b - a)))
    u = (b - a) / length
    n = np.array([-u[1], u[0]])
    if np.dot(np.asarray(corridor_side, dtype=np.float64) - a, n) < 0:
        n = -n
    return _Wall(a, u, n, length)


def _draw_wall(b: WorldBuilder, wall: _Wall, features: list[Feature], kind: str, side_length: float) -> None:
    """The wall's segments of ``kind`` between its features, and each feature's own segments."""
    s = 0.0
    for f in sorted(features, key=lambda f: f.s0):
        if f.s0 > s:
            b.segment(wall.at(s), wall.at(f.s0), kind)
        if f.kind == "alcove" or (f.kind == "door" and not f.open and f.depth > 0):
            what = "alcove" if f.kind == "alcove" else "door"
            b.polyline([wall.at(f.s0), wall.at(f.s0, -f.depth), wall.at(f.s1, -f.depth), wall.at(f.s1)], what)
        elif f.kind == "door" and not f.open:
            b.segment(wall.at(f.s0), wall.at(f.s1), "door")
        elif f.kind == "door":
            # The leaf swung open into the room, hinged at the jamb nearer the wall's start.
            b.segment(wall.at(f.s0), wall.at(f.s0, -0.95 * (f.s1 - f.s0)), "door")
        elif f.kind == "pilaster":
            b.polyline([wall.at(f.s0), wall.at(f.s0, f.depth), wall.at(f.s1, f.depth), wall.at(f.s1)], "pilaster")
        elif f.kind == "side_corridor":
            d = side_length
            b.polyline([wall.at(f.s0), wall.at(f.s0, -d), wall.at(f.s1, -d), wall.at(f.s1)], "side_corridor")
        s = f.s1
    if s < wall.length:
        b.segment(wall.at(s), wall.at(wall.length), kind)


class Building:
    """Geometry of one floor: the walls to scan, the robot's route, the lines to measure."""

    def __init__(self, layout: BuildingLayoutParams) -> None:
        self.layout = lay = layout
        self.length, self.width, self.corridor = lay.outer_length, lay.outer_width, lay.corridor_width
        L, W, w = self.length, self.width, self.corridor
        if lay.plan == "eight":
            xm = L / 2.0
            self.blocks = ((w, xm - w / 2.0), (xm + w / 2.0, L - w))
        else:
            self.blocks = ((w, L - w),)
        # The outer walls anticlockwise from the south-west corner, each facing into the building.
        centre = (L / 2.0, W / 2.0)
        self.outer_walls = {
            "south": _wall((0.0, 0.0), (L, 0.0), centre),
            "east": _wall((L, 0.0), (L, W), centre),
            "north": _wall((L, W), (0.0, W), centre),
            "west": _wall((0.0, W), (0.0, 0.0), centre),
        }

    @property
    def loop_length(self) -> float:
        return self.layout.loop_length

    # -- the outer walls' features -----------------------------------------------------------------

    def side_corridors(self) -> dict[str, Feature]:
        """The dead-end side corridors, by wall: south and north 0.62 of the way along the wall (one
        in each half of the floor, clear of an ``eight``'s cross corridor), east and west in the middle."""
        lay, w = self.layout, self.corridor
        out = {}
        for side, frac in list(zip(("south", "north", "east", "west"), (0.62, 0.62, 0.5, 0.5)))[: lay.side_corridors]:
            c = frac * self.outer_walls[side].length
            out[side] = Feature("side_corridor", c - w / 2.0, c + w / 2.0)
        return out

    def outer_features(self, side: str) -> list[Feature]:
        """The features of one outer wall: its side corridor, then alcoves evenly along the long
        walls' straight part, then pilasters every pilaster_spacing where they fit."""
        lay, w = self.layout, self.corridor
        wall = self.outer_walls[side]
        lo, hi = w + MARGIN, wall.length - w - MARGIN
        out = [f for s, f in self.side_corridors().items() if s == side]

        def fits(s0: float, s1: float) -> bool:
            return lo <= s0 and s1 <= hi and all(s1 + MARGIN <= f.s0 or f.s1 + MARGIN <= s0 for f in out)

        if side in ("south", "north"):
            for k in range(lay.alcoves):
                c = lo + (k + 0.5) * (hi - lo) / lay.alcoves
                s0, s1 = c - lay.alcove_width / 2.0, c + lay.alcove_width / 2.0
                if fits(s0, s1):
                    out.append(Feature("alcove", s0, s1, lay.alcove_depth))
            if lay.pilaster_spacing > 0:
                for c in np.arange(lo + lay.pilaster_spacing / 2.0, hi, lay.pilaster_spacing):
                    s0, s1 = float(c) - lay.pilaster_width / 2.0, float(c) + lay.pilaster_width / 2.0
                    if fits(s0, s1):
                        out.append(Feature("pilaster", s0, s1, lay.pilaster_depth))
        return sorted(out, key=lambda f: f.s0)

    # -- the rooms -----------------------------------------------------------------------------------

    def room_edges(self, block: tuple[float, float]) -> np.ndarray:
        """x of the partitions of a block's rooms, its two ends included: equal rooms no wider than room_width."""
        x0, x1 = block
        n = max(int(np.ceil((x1 - x0) / self.layout.room_width - 1e-9)), 1)
        return np.linspace(x0, x1, n + 1)

    def doors(self, block: tuple[float, float], south: bool) -> list[Feature]:
        """The doors of a block's south (or north) row of rooms, along that corridor wall from its
        start (the block wall runs west to east on the south side, east to west on the north: the
        same way as the outer wall facing it). Rooms alternate their door's end; the k-th door of
        the row stands open when the running share of open doors passes a whole number."""
        lay = self.layout
        x0, x1 = block
        edges = self.room_edges(block)
        out = []
        for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            lo, hi = (a - x0, b - x0) if south else (x1 - b, x1 - a)
            s0 = lo + DOOR_INSET if k % 2 == 0 else hi - DOOR_INSET - lay.door_width
            is_open = np.floor((k + 1) * lay.open_doors + 0.5) > np.floor(k * lay.open_doors + 0.5)
            out.append(Feature("door", s0, s0 + lay.door_width, lay.door_recess, bool(is_open)))
        return out

    # -- the world -------------------------------------------------------------------------------

    def static_builder(self) -> WorldBuilder:
        lay, L, W, w = self.layout, self.length, self.width, self.corridor
        b = WorldBuilder()
        for side, wall in self.outer_walls.items():
            _draw_wall(b, wall, self.outer_features(side), "outer_wall", lay.side_corridor_length)
        y0, y1, ym = w, W - w, W / 2.0
        for x0, x1 in self.blocks:
            south = _wall((x0, y0), (x1, y0), (0.5 * (x0 + x1), y0 - 1.0))
            north = _wall((x1, y1), (x0, y1), (0.5 * (x0 + x1), y1 + 1.0))
            _draw_wall(b, south, self.doors((x0, x1), south=True), "block_wall", 0.0)
            _draw_wall(b, north, self.doors((x0, x1), south=False), "block_wall", 0.0)
            b.segment((x0, y0), (x0, y1), "block_wall")
            b.segment((x1, y0), (x1, y1), "block_wall")
            b.segment((x0, ym), (x1, ym), "partition")
            for x in self.room_edges((x0, x1))[1:-1]:
                b.segment((float(x), y0), (float(x), y1), "partition")
        return b

    def static_world(self) -> World:
        return self.static_builder().build()

    def world(self, rng: np.random.Generator | None = None) -> World:
        """The world to scan: the static floor (nothing in it moves or is drawn at random; ``rng`` is
        taken for the same call as the hen house's)."""
        return self.static_world()

    # -- the robot's route -------------------------------------------------------------------------

    def junctions(self) -> list[tuple[float, float]]:
        """Centres (building frame) of the places where a corridor meets the ring: the side corridors'
        mouths and the cross corridor's two ends."""
        c = self.corridor / 2.0
        out = []
        for side, f in self.side_corridors().items():
            out.append(self.outer_walls[side].at(0.5 * (f.s0 + f.s1), c))
        if self.layout.plan == "eight":
            out += [(self.length / 2.0, c), (self.length / 2.0, self.width - c)]
        return out

    def start(self, path: BuildingPathParams) -> tuple[float, float]:
        c = self.corridor / 2.0
        return c + path.start_at * (self.length - 2.0 * c), c

    def route(self, path: BuildingPathParams) -> np.ndarray:
        """Corner points (k, 2) of the route in the building frame, before smoothing (see
        :class:`~coopslam.sim.building_params.BuildingPathParams`): corridor centre lines throughout."""
        L, W, c = self.length, self.width, self.corridor / 2.0
        start = self.start(path)
        lap = [(L - c, c), (L - c, W - c), (c, W - c), (c, c), start]
        pts = [start] + lap * path.laps
        if self.layout.plan == "eight":
            pts += [(L / 2.0, c), (L / 2.0, W - c), (c, W - c), (c, c), start]
        p = np.array(pts, dtype=np.float64)
        done = float(np.sum(np.hypot(*np.diff(p, axis=0).T)))
        # Then on round the ring for ``overlap`` metres.
        more = np.array(lap * (int(path.overlap // self.loop_length) + 1), dtype=np.float64)
        return _cut(np.vstack((p, more)), done + path.overlap)

    # -- what to measure -------------------------------------------------------------------------

    def lengths(self) -> dict[str, float]:
        lay = self.layout
        return {
            "loop_length": lay.loop_length,
            "corridor_width": lay.corridor_width,
            "building_length": self.length,
            "building_width": self.width,
            "block_length": lay.block_length,
            "block_width": lay.block_width,
        }

    def truth_lines(self, spacing: float = 2.0) -> list[TruthLineSpec]:
        """Candidate lines: across the ring corridors every ``spacing`` metres, and along the middle of
        each ring corridor from end wall to end wall (building length and width)."""
        L, W, w, c = self.length, self.width, self.corridor, self.corridor / 2.0
        out = []
        for name, y in (("south", c), ("north", W - c)):
            out.append(TruthLineSpec("building_length", f"{name} corridor", (L / 2 - 0.5, y), (L / 2 + 0.5, y)))
        for name, x in (("west", c), ("east", L - c)):
            out.append(TruthLineSpec("building_width", f"{name} corridor", (x, W / 2 - 0.5), (x, W / 2 + 0.5)))
        for x in np.arange(w + spacing / 2.0, L - w, spacing):
            x = float(x)
            out.append(TruthLineSpec("corridor_width", f"south x{x:.2f}", (x, c - 0.05), (x, c + 0.05)))
            out.append(TruthLineSpec("corridor_width", f"north x{x:.2f}", (x, W - c - 0.05), (x, W - c + 0.05)))
        for y in np.arange(w + spacing / 2.0, W - w, spacing):
            y = float(y)
            out.append(TruthLineSpec("corridor_width", f"west y{y:.2f}", (c - 0.05, y), (c + 0.05, y)))
            out.append(TruthLineSpec("corridor_width", f"east y{y:.2f}", (L - c - 0.05, y), (L - c + 0.05, y)))
        return out

    def true_length(self, quantity: str) -> float:
        return {"corridor_width": self.corridor, "building_length": self.length, "building_width": self.width}[quantity]

    @staticmethod
    def unknown_value(quantity: str) -> float:
        """Every wall is solid: a measurement sees through unknown cells (shadows) to it."""
        return 0.0

    def checked_truth_lines(self, spacing: float = 2.0, side: float = SIDE_CHECK) -> list[TruthLineSpec]:
        """The :meth:`truth_lines` whose two edges, cast as solid rays in the world, are the intended
        walls exactly the true length apart, along the line and ``side`` metres either side of it
        (a measurement finds the walls over a band across the line: a door, alcove, pilaster or
        opening within it drops the line), with the edges on the line."""
        world = self.static_world()
        reach = float(np.hypot(self.length, self.width)) + 1.0
        out = []
        for ln in self.truth_lines(spacing):
            a, b = np.array(ln.p_from), np.array(ln.p_to)
            u = (b - a) / np.hypot(*(b - a))
            across = np.array([-u[1], u[0]])
            edges = [self._edges(world, a + d * across, b + d * across, reach, ln.quantity) for d in (0.0, -side, side)]
            if all(e is not None for e in edges):
                e1, e2 = edges[0]
                out.append(dataclasses.replace(ln, edge_from=tuple(e1.tolist()), edge_to=tuple(e2.tolist())))
        return out

    def _edges(self, world: World, a: np.ndarray, b: np.ndarray, reach: float, quantity: str):
        """The walls met from a towards b and from b back, when they are of the quantity's kinds and
        its true length apart; else None."""
        u = (b - a) / np.hypot(*(b - a))
        fwd = world.cast_rays(a, [np.arctan2(u[1], u[0])], reach)
        back = world.cast_rays(b, [np.arctan2(-u[1], -u[0])], reach)
        if not (np.isfinite(fwd.ranges[0]) and np.isfinite(back.ranges[0])):
            return None
        e1, e2 = a + fwd.ranges[0] * u, b - back.ranges[0] * u
        kinds = {world.kinds[fwd.kind[0]], world.kinds[back.kind[0]]}
        right = abs(np.hypot(*(e1 - e2)) - self.true_length(quantity)) < 1e-6
        return (e1, e2) if right and kinds <= _EDGE_KINDS[quantity] else None


def _cut(points: np.ndarray, length: float) -> np.ndarray:
    """The polyline ``points`` (k, 2) cut ``length`` metres along it."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    ends = np.cumsum(seg)
    i = int(np.searchsorted(ends, length - 1e-9))
    if i >= seg.shape[0]:
        return points
    f = (length - (ends[i] - seg[i])) / seg[i]
    return np.vstack((points[: i + 1], points[i] + f * (points[i + 1] - points[i])))
