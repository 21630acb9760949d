"""The parametric layered-cage house (see :class:`~coopslam.sim.params.LayoutParams`).

House frame: x along the house from the inner face of the near end wall (x = 0) to the far one
(x = house_length); y across it from the inner face of one side wall (y = 0) to the other. From
y = 0 up: a side aisle, then rows and aisles alternating, then a side aisle.

A cage row is a block of wire-mesh faces (the two long sides a beam may pass), solid end panels,
a solid centre partition between its two back-to-back halves, mesh dividers between cages, and
frame posts flush with the faces. Hens stand in some cages. Pillars stand against the middle of each
row end; fans sit in openings of the side walls near the far end, behind guards a beam mostly passes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .params import LayoutParams, PathParams
from .world import Mover, World, WorldBuilder

__all__ = ["Henhouse", "Row", "Aisle", "TruthLineSpec"]

# Kinds a beam can hit; the truth outline keeps the ones a plan of the house shows.
OUTLINE_KINDS = ("end_wall", "side_wall", "fan_guard", "cage_face", "row_end", "feed_trough", "pillar")


@dataclass(frozen=True)
class Row:
    """A cage row's outer box in the house frame."""

    x0: float
    x1: float
    y0: float
    y1: float

    @property
    def yc(self) -> float:
        return 0.5 * (self.y0 + self.y1)


@dataclass(frozen=True)
class Aisle:
    """A lengthwise aisle between y0 and y1; ``inner``: between two rows (else along a side wall)."""

    y0: float
    y1: float
    inner: bool

    @property
    def yc(self) -> float:
        return 0.5 * (self.y0 + self.y1)

    @property
    def width(self) -> float:
        return self.y1 - self.y0


@dataclass(frozen=True)
class TruthLineSpec:
    """A place to measure ``quantity`` in the house frame: the two edges are the first surfaces met from
    ``p_from`` looking towards ``p_to`` and from ``p_to`` looking back (see :mod:`coopslam.evaluation.measure`)."""

    quantity: str
    label: str
    p_from: tuple[float, float]
    p_to: tuple[float, float]
    edge_from: tuple[float, float] | None = None  # the true faces, once checked
    edge_to: tuple[float, float] | None = None


class Henhouse:
    """Geometry of one house: rows, aisles, the world to scan, the robot's route, the truth lines."""

    def __init__(self, layout: LayoutParams) -> None:
        self.layout = lay = layout
        self.length = lay.house_length
        self.width = lay.house_width
        self.near_cross, self.far_cross = lay.cross_aisles
        x0, x1 = self.near_cross, self.near_cross + lay.row_length
        pitch = lay.row_depth + lay.aisle_width
        self.rows = tuple(
            Row(x0, x1, lay.side_aisle_width + k * pitch, lay.side_aisle_width + k * pitch + lay.row_depth)
            for k in range(lay.rows)
        )
        aisles = []
        if lay.side_aisle_width > 0:
            aisles.append(Aisle(0.0, self.rows[0].y0, inner=False))
        for a, b in zip(self.rows[:-1], self.rows[1:]):
            aisles.append(Aisle(a.y1, b.y0, inner=True))
        if lay.side_aisle_width > 0:
            aisles.append(Aisle(self.rows[-1].y1, self.width, inner=False))
        self.aisles = tuple(aisles)

    # -- the world -------------------------------------------------------------------------------

    def fan_openings(self) -> list[tuple[float, float]]:
        """x intervals of the fan openings (the same in both side walls), from the far end inwards."""
        lay = self.layout
        gap = 1.0
        out = []
        for k in range(lay.fan_openings):
            hi = self.length - gap - k * (lay.fan_width + gap)
            lo = hi - lay.fan_width
            if lo < gap:
                break
            out.append((lo, hi))
        return out[::-1]

    def divider_xs(self, row: Row) -> np.ndarray:
        """x of the cage dividers of a row: every divider_spacing, none closer than half of it to the end."""
        s = self.layout.divider_spacing
        xs = row.x0 + s * np.arange(1, int(np.floor(self.layout.row_length / s - 1e-9)) + 1)
        return xs[row.x1 - xs >= 0.5 * s]

    def static_builder(self) -> WorldBuilder:
        """Walls, rows, pillars: everything that does not move."""
        lay, L, W = self.layout, self.length, self.width
        b = WorldBuilder()
        b.segment((0.0, 0.0), (0.0, W), "end_wall")
        b.segment((L, 0.0), (L, W), "end_wall")
        openings = self.fan_openings()
        for y in (0.0, W):
            x = 0.0
            for lo, hi in openings:
                b.segment((x, y), (lo, y), "side_wall")
                b.segment((lo, y), (hi, y), "fan_guard", lay.fan_pass)
                x = hi
            b.segment((x, y), (L, y), "side_wall")
        td, pr = lay.feed_trough_depth, lay.post_radius
        for row in self.rows:
            x0, x1, y0, y1, yc = row.x0, row.x1, row.y0, row.y1, row.yc
            for y in (y0, y1):
                b.segment((x0, y), (x1, y), "cage_face", lay.mesh_pass)
            b.segment((x0, y0), (x0, y1), "row_end")
            b.segment((x1, y0), (x1, y1), "row_end")
            b.segment((x0, yc), (x1, yc), "partition")
            for x in self.divider_xs(row):
                b.segment((x, y0), (x, yc), "divider", lay.divider_pass)
                b.segment((x, yc), (x, y1), "divider", lay.divider_pass)
            n_post = max(int(np.floor((lay.row_length - 2 * pr) / lay.post_spacing)), 1)
            for x in np.linspace(x0 + pr, x1 - pr, n_post + 1):
                b.circle((x, y0 + pr), pr, "post")
                b.circle((x, y1 - pr), pr, "post")
            if td > 0:
                for y, s in ((y0, -1.0), (y1, 1.0)):
                    yt = y + s * td
                    b.polyline([(x0, y), (x0, yt), (x1, yt), (x1, y)], "feed_trough")
            if lay.pillars:
                r = lay.pillar_radius
                b.circle((x0 - r, yc), r, "pillar")
                b.circle((x1 + r, yc), r, "pillar")
        return b

    def static_world(self) -> World:
        return self.static_builder().build()

    def world(self, rng: np.random.Generator) -> World:
        """The static world plus hens in the cages (where, drawn from ``rng``), people and loose birds
        (their routes drawn from ``rng``)."""
        lay, L, W = self.layout, self.length, self.width
        b = self.static_builder()
        rh = 0.12
        for row in self.rows:
            edges = np.concatenate(([row.x0], self.divider_xs(row), [row.x1]))
            for lo, hi in zip(edges[:-1], edges[1:]):
                for y_lo, y_hi in ((row.y0, row.yc), (row.yc, row.y1)):
                    if rng.random() >= lay.caged_hens or hi - lo < 2 * rh + 0.1 or y_hi - y_lo < 2 * rh + 0.1:
                        continue
                    x = rng.uniform(lo + rh + 0.05, hi - rh - 0.05)
                    y = rng.uniform(y_lo + rh + 0.05, y_hi - rh - 0.05)
                    b.circle((x, y), rh, "hen")
        x_r0, x_r1 = self.rows[0].x0, self.rows[0].x1
        for k in range(lay.people):
            # Back and forth across a cross aisle, between the robot's route and the end wall.
            far = k % 2 == 0
            x = L - min(0.4, self.far_cross / 4) if far else min(0.4, self.near_cross / 4)
            walk = np.array([[x, 0.4], [x, W - 0.4]])
            b.mover(Mover(walk, 0.7, 0.2, "person", float(rng.uniform(0, 2 * (W - 0.8)))))
        rb = 0.12
        for k in range(lay.birds):
            # A loose bird wanders between a row end and the robot's route along the cross aisle.
            far = k % 2 == 0
            room = (self.far_cross if far else self.near_cross) / 2 - 0.5
            lo, hi = 0.1 + rb, max(0.1 + rb, room)
            dx = rng.uniform(lo, hi, 5)
            xs = x_r1 + dx if far else x_r0 - dx
            ys = rng.uniform(rb + 0.1, W - rb - 0.1, 5)
            b.mover(Mover(np.column_stack((xs, ys)), 0.25, rb, "bird", float(rng.uniform(0, 10))))
        return b.build()

    def free_span(self, aisle: Aisle) -> tuple[float, float]:
        """The y interval of an aisle left free by the feed troughs in front of its cage faces."""
        td = self.layout.feed_trough_depth
        lo = aisle.y0 + (td if aisle.inner or aisle.y0 > 0 else 0.0)
        hi = aisle.y1 - (td if aisle.inner or aisle.y1 < self.width else 0.0)
        return lo, hi

    # -- the robot's route -----------------------------------------------------------------------

    def route(self, path: PathParams) -> np.ndarray:
        """Corner points (k, 2) of the reciprocating loop in the house frame, before smoothing.

        Along the centre of every aisle (ValueError when the robot does not fit one), turning in the
        middle of the cross aisles, back to the start and (when the loop ends beside the start)
        ``overlap`` metres on."""
        if not self.aisles:
            raise ValueError("no aisle to drive: one row and no side aisles")
        need = path.robot_width + 2 * path.min_clearance
        ys = []
        for i, aisle in enumerate(self.aisles):
            lo, hi = self.free_span(aisle)
            if hi - lo < need:
                raise ValueError(
                    f"aisle {i + 1} ({hi - lo:.3f} m free) fits no robot {path.robot_width} m wide "
                    f"with {path.min_clearance} m clearance each side"
                )
            ys.append(0.5 * (lo + hi))
        x_near, x_far = self.near_cross / 2, self.length - self.far_cross / 2
        pts = [(x_near, ys[0])]
        for i, y in enumerate(ys):
            x_end = x_far if i % 2 == 0 else x_near
            if i > 0:
                pts.append((pts[-1][0], y))
            pts.append((x_end, y))
        if pts[-1][0] == x_near:  # an even count: back along the near cross aisle, then on again
            if len(ys) > 1:
                pts.append((x_near, ys[0]))
            if path.overlap > 0:
                pts.append((x_near + path.overlap, ys[0]))
        else:  # an odd count: along the far cross aisle and down the first aisle again
            if len(ys) > 1:
                pts.append((x_far, ys[0]))
            pts.append((x_near, ys[0]))
        return np.array(pts, dtype=np.float64)

    # -- what to measure -------------------------------------------------------------------------

    def lengths(self) -> dict[str, float]:
        lay = self.layout
        return {
            "house_length": lay.house_length,
            "aisle_width": lay.aisle_width,
            "row_length": lay.row_length,
            "house_width": self.width,
            "row_depth": lay.row_depth,
            "side_aisle_width": lay.side_aisle_width,
            "near_cross_aisle": self.near_cross,
            "far_cross_aisle": self.far_cross,
        }

    def truth_lines(self, n_along: int = 10) -> list[TruthLineSpec]:
        """Candidate measurement lines for house length, aisle width (cage distance) and row length."""
        lay, L = self.layout, self.length
        out = []
        for i, a in enumerate(self.aisles):
            for dy in (-0.15, 0.0, 0.15):
                if abs(dy) > a.width / 2 - 0.1:
                    continue
                y = a.yc + dy
                label = f"aisle {i + 1} y{dy:+.2f}"
                out.append(TruthLineSpec("house_length", label, (L / 2 - 0.5, y), (L / 2 + 0.5, y)))
        row0 = self.rows[0]
        xs = np.linspace(row0.x0 + 1.0, row0.x1 - 1.0, n_along) if lay.row_length > 2.5 else [0.5 * (row0.x0 + row0.x1)]
        for i, a in enumerate(self.aisles):
            if not a.inner:
                continue
            for x in xs:
                x = float(x)
                out.append(TruthLineSpec("aisle_width", f"aisle {i + 1} x{x:.2f}", (x, a.yc - 0.05), (x, a.yc + 0.05)))
        # Along a row, just inside its faces and a little deeper (clear of the pillars on its centre line).
        insets = (min(0.15, 0.12 * lay.row_depth), min(0.3, 0.25 * lay.row_depth))
        dn, df = min(0.5, self.near_cross / 2), min(0.5, self.far_cross / 2)
        for k, row in enumerate(self.rows):
            for y in sorted([row.y0 + d for d in insets] + [row.y1 - d for d in insets]):
                label = f"row {k + 1} y{y - row.y0:.2f}"
                out.append(TruthLineSpec("row_length", label, (row.x0 - dn, y), (row.x1 + df, y)))
        return out

    @staticmethod
    def unknown_value(quantity: str) -> float:
        """How measuring treats unknown cells (:mod:`coopslam.evaluation.measure`): the cage faces are
        wire mesh that a map often leaves unknown where beams pass, so an aisle ends where its free
        space does; walls and row end panels are solid, and a measurement sees through shadows to them."""
        return 1.0 if quantity == "aisle_width" else 0.0

    def true_length(self, quantity: str) -> float:
        lay = self.layout
        return {
            "house_length": lay.house_length,
            "aisle_width": lay.aisle_width - 2 * lay.feed_trough_depth,
            "row_length": lay.row_length,
        }[quantity]

    def checked_truth_lines(self, n_along: int = 10) -> list[TruthLineSpec]:
        """The :meth:`truth_lines` whose two edges, found by casting solid rays in the static world,
        are the intended surfaces at exactly the true length apart (an obstacle in the way drops a
        line), with those edges."""
        world = self.static_world()
        reach = float(np.hypot(self.length, self.width)) + 1.0
        out = []
        for ln in self.truth_lines(n_along):
            a, b = np.array(ln.p_from), np.array(ln.p_to)
            u = (b - a) / np.hypot(*(b - a))
            fwd = world.cast_rays(a, [np.arctan2(u[1], u[0])], reach)
            back = world.cast_rays(b, [np.arctan2(-u[1], -u[0])], reach)
            if not (np.isfinite(fwd.ranges[0]) and np.isfinite(back.ranges[0])):
                continue
            e1, e2 = a + fwd.ranges[0] * u, b - back.ranges[0] * u
            kinds = {world.kinds[fwd.kind[0]], world.kinds[back.kind[0]]}
            right = abs(np.hypot(*(e1 - e2)) - self.true_length(ln.quantity)) < 1e-6
            if right and kinds <= _EDGE_KINDS[ln.quantity]:
                out.append(dataclasses.replace(ln, edge_from=tuple(e1.tolist()), edge_to=tuple(e2.tolist())))
        return out


_EDGE_KINDS = {
    "house_length": {"end_wall"},
    "aisle_width": {"cage_face", "post", "feed_trough"},
    "row_length": {"row_end"},
}
