"""The hen house in 3D and a vectorized 3D ray caster.

:func:`extrude_henhouse` lifts the plan of :class:`~coopslam.sim.henhouse.Henhouse` into vertical
surfaces: each 2D segment becomes a vertical rectangle between two heights, each circle a vertical
cylinder (see :class:`House3DParams` for the heights per kind). Walls and pillars reach the roof; cage
rows (faces, end panels, partitions, dividers, posts) are ``cage_height`` tall, their faces wire mesh
with the 2D pass probability and a solid feed-trough strip at the front of each tier; fans sit in the
side walls between ``fan_bottom`` and ``fan_top``. The floor is the plane ``z = 0`` everywhere, the roof
the plane ``z = roof_height`` over the house.

Mesh, as in 2D: a ray crossing a surface of pass probability ``p`` at incidence φ from its (horizontal)
normal passes with probability ``p · cos φ``, one independent draw per crossing.

Casting (:meth:`World3D.cast`): the rays of one lidar frame start close together (the sensor moves a few
centimetres during a frame). Every primitive's azimuth span, seen from the rays' mean origin and widened
for the spread of origins, is binned onto ``bins`` azimuth bins; a ray is tested only against the
primitives of its bin that it can reach before it meets the floor or the roof (and that it does not pass
over). :meth:`World3D.cast_reference` tests every ray against every primitive: the reference twin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..se2 import wrap_angle
from .henhouse import Henhouse
from .world import Mover, RayHits

__all__ = ["House3DParams", "World3D", "extrude_henhouse", "FLOOR", "ROOF"]

TWO_PI = 2.0 * np.pi
FLOOR, ROOF = "floor", "roof"


class House3DParams(BaseModel):
    """Heights of the 3D house, metres above the floor."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    roof_height: float = Field(3.0, gt=0, description="flat roof (ceiling) over the house")
    cage_height: float = Field(1.9, gt=0, description="top of the cage rows (faces, panels, dividers, posts)")
    tiers: int = Field(3, ge=1, le=10, description="cage tiers, stacked from tier_base to cage_height")
    tier_base: float = Field(0.1, ge=0, description="bottom of the lowest tier")
    trough_height: float = Field(0.1, ge=0, description="solid feed-trough strip in the face at each tier's bottom")
    fan_bottom: float = Field(0.4, ge=0)
    fan_top: float = Field(1.6, gt=0)
    person_height: float = Field(1.75, gt=0)
    bird_height: float = Field(0.4, gt=0)

    @model_validator(mode="after")
    def _order(self) -> House3DParams:
        if self.cage_height >= self.roof_height:
            raise ValueError("cage_height must be below roof_height")
        if not self.fan_bottom < self.fan_top < self.roof_height:
            raise ValueError("need fan_bottom < fan_top < roof_height")
        tier = (self.cage_height - self.tier_base) / self.tiers
        if self.tier_base >= self.cage_height or self.trough_height >= tier:
            raise ValueError("the feed-trough strips fill the tiers (trough_height, tier_base, tiers, cage_height)")
        return self


@dataclass(frozen=True, eq=False)
class World3D:
    """Vertical primitives plus the floor and roof planes.

    segments: float64 (N, 4) x0 y0 x1 y1; segment_z: (N, 2) z0 z1; segment_pass, segment_kind (N,).
    circles: float64 (M, 3) x y r; circle_z: (M, 2); circle_pass, circle_kind (M,).
    movers: moving cylinders, ``mover_z`` (K, 2) their heights. roof_box: x0 y0 x1 y1 where the roof is.
    kinds: names the kind indices refer to (``floor`` and ``roof`` included).
    """

    segments: np.ndarray
    segment_z: np.ndarray
    segment_pass: np.ndarray
    segment_kind: np.ndarray
    circles: np.ndarray
    circle_z: np.ndarray
    circle_pass: np.ndarray
    circle_kind: np.ndarray
    kinds: tuple[str, ...]
    roof_height: float
    roof_box: tuple[float, float, float, float]
    movers: tuple[Mover, ...] = ()
    mover_z: np.ndarray | None = None

    def kind_index(self, name: str) -> int:
        return self.kinds.index(name)

    def _circles_at(self, time: float | None):
        if time is None or not self.movers:
            return self.circles, self.circle_z, self.circle_pass, self.circle_kind
        moving = np.array([[*m.position(time), m.radius] for m in self.movers])
        kinds = np.array([self.kinds.index(m.kind) for m in self.movers], dtype=np.int64)
        return (
            np.vstack((self.circles, moving)),
            np.vstack((self.circle_z, self.mover_z)),
            np.concatenate((self.circle_pass, np.zeros(len(self.movers)))),
            np.concatenate((self.circle_kind, kinds)),
        )

    # -- casting ----------------------------------------------------------------------------------

    def cast(self, origins, directions, max_range: float, *, time: float | None = None,
             rng: np.random.Generator | None = None, bins: int = 720) -> RayHits:
        """First hits of rays ``origins + t · directions``: origins (n, 3) or (3,), unit directions (n, 3),
        world frame. time: places the movers (None: left out); rng: draws the mesh crossings (None: solid)."""
        o, d = _rays(origins, directions)
        n = d.shape[0]
        if n == 0:
            return RayHits(np.zeros(0), np.zeros(0, dtype=np.int64))
        centre = o[:, :2].mean(axis=0)
        spread = float(np.max(np.hypot(*(o[:, :2] - centre).T))) + 1e-6
        reach, slope, plane = self._planes(o, d, max_range)
        segs, circs = self._near(centre, max_range + spread, time)
        inc = TWO_PI / bins
        ray_bin = np.floor((np.arctan2(d[:, 1], d[:, 0]) + np.pi) / inc).astype(np.int64) % bins

        def pairs(lo, width, dmin, z):
            # Bins each primitive covers, widened by the spread of the origins.
            pad = np.where(dmin > spread, np.arcsin(np.clip(spread / np.maximum(dmin, 1e-12), 0, 1)), np.pi)
            lo, width = lo - pad, np.minimum(width + 2 * pad, TWO_PI)
            k0 = np.floor((lo + np.pi) / inc).astype(np.int64) - 1
            k1 = k0 + np.ceil(width / inc).astype(np.int64) + 2
            count = np.minimum(k1 - k0 + 1, bins)
            owner = np.repeat(np.arange(lo.shape[0]), count)
            start = np.repeat(np.cumsum(count) - count, count)
            b = (np.repeat(k0, count) + np.arange(owner.shape[0]) - start) % bins
            order = np.argsort(b, kind="stable")
            owner, b = owner[order], b[order]
            first = np.searchsorted(b, np.arange(bins + 1))
            # Rays × the primitives of their bin.
            cnt = first[ray_bin + 1] - first[ray_bin]
            ray = np.repeat(np.arange(n), cnt)
            pstart = np.repeat(np.cumsum(cnt) - cnt, cnt)
            prim = owner[np.repeat(first[ray_bin], cnt) + np.arange(ray.shape[0]) - pstart]
            # Reachable before the floor/roof, and not passed over (rising) or under (falling).
            near = np.maximum(dmin[prim] - spread, 0.0)
            z_near, k = o[ray, 2] + slope[ray] * near, slope[ray]
            ok = (near <= reach[ray]) & ((k <= 0) | (z_near <= z[prim, 1])) & ((k >= 0) | (z_near >= z[prim, 0]))
            return ray[ok], prim[ok]

        hits = [plane]
        a, e, sz, sp, sk, s_lo, s_w, s_dmin = segs
        if a.shape[0]:
            ray, j = pairs(s_lo, s_w, s_dmin, sz)
            hits.append(_segment_hits(o[ray], d[ray], ray, a[j], e[j], sz[j], sp[j], sk[j], max_range))
        c, r, cz, cp, ck, c_lo, c_w, c_dmin = circs
        if c.shape[0]:
            ray, j = pairs(c_lo, c_w, c_dmin, cz)
            hits.append(_circle_hits(o[ray], d[ray], ray, c[j], r[j], cz[j], cp[j], ck[j], max_range))
        return _resolve(hits, n, rng)

    def cast_reference(self, origins, directions, max_range: float, *, time: float | None = None,
                       rng: np.random.Generator | None = None) -> RayHits:
        """:meth:`cast` by testing every ray against every primitive."""
        o, d = _rays(origins, directions)
        n = d.shape[0]
        _, _, plane = self._planes(o, d, max_range)
        circ, cz, cp, ck = self._circles_at(time)
        ray, j = np.divmod(np.arange(n * self.segments.shape[0]), max(self.segments.shape[0], 1))
        s = self.segments
        hits = [
            plane,
            _segment_hits(o[ray], d[ray], ray, s[j, :2], s[j, 2:] - s[j, :2], self.segment_z[j],
                          self.segment_pass[j], self.segment_kind[j], max_range),
        ]
        ray, j = np.divmod(np.arange(n * circ.shape[0]), max(circ.shape[0], 1))
        hits.append(_circle_hits(o[ray], d[ray], ray, circ[j, :2], circ[j, 2], cz[j], cp[j], ck[j], max_range))
        return _resolve(hits, n, rng)

    def _planes(self, o, d, max_range):
        """Horizontal reach of each ray before the floor/roof (or max_range), its slope dz/ds, and the
        floor/roof hits as a hit group."""
        n = d.shape[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(d[:, 2] < 0, -o[:, 2] / d[:, 2], np.inf)
            t_roof = np.where(d[:, 2] > 0, (self.roof_height - o[:, 2]) / d[:, 2], np.inf)
            x0, y0, x1, y1 = self.roof_box
            px, py = o[:, 0] + t_roof * d[:, 0], o[:, 1] + t_roof * d[:, 1]
            under = (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
            t_roof = np.where(under, t_roof, np.inf)
            horiz = np.hypot(d[:, 0], d[:, 1])
            slope = d[:, 2] / np.maximum(horiz, 1e-12)
        t = np.minimum(np.minimum(t_floor, t_roof), max_range)
        reach = t * horiz
        is_floor = t_floor <= t_roof
        t_plane = np.where(is_floor, t_floor, t_roof)
        ok = np.isfinite(t_plane) & (t_plane <= max_range) & (t_plane > 1e-9)
        kind = np.where(is_floor, self.kind_index(FLOOR), self.kind_index(ROOF))
        idx = np.arange(n)
        plane = (idx[ok], t_plane[ok], np.zeros(int(ok.sum())), kind[ok])
        return reach, slope, plane

    def _near(self, centre, max_range, time):
        """Primitives within max_range of ``centre``, with their azimuth spans and nearest distances
        as seen from it."""
        seg = self.segments
        a, b = seg[:, :2] - centre, seg[:, 2:] - centre
        e = b - a
        ee = np.einsum("ij,ij->i", e, e)
        u = np.clip(-np.einsum("ij,ij->i", a, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        dist = np.hypot(a[:, 0] + u * e[:, 0], a[:, 1] + u * e[:, 1])
        ks = np.flatnonzero(dist <= max_range)
        a, e = a[ks], e[ks]
        aa = np.arctan2(a[:, 1], a[:, 0])
        ab = np.arctan2(a[:, 1] + e[:, 1], a[:, 0] + e[:, 0])
        dd = wrap_angle(ab - aa)
        segs = (seg[ks, :2], seg[ks, 2:] - seg[ks, :2], self.segment_z[ks], self.segment_pass[ks], self.segment_kind[ks],
                np.where(dd >= 0, aa, ab), np.abs(dd), dist[ks])
        circ, cz, cp, ck = self._circles_at(time)
        c = circ[:, :2] - centre
        cd = np.hypot(c[:, 0], c[:, 1])
        kc = np.flatnonzero(cd - circ[:, 2] <= max_range)
        c, r, cd = c[kc], circ[kc, 2], cd[kc]
        half = np.where(cd > r, np.arcsin(np.clip(r / np.maximum(cd, 1e-12), 0.0, 1.0)), np.pi)
        circs = (circ[kc, :2], r, cz[kc], cp[kc], ck[kc], np.arctan2(c[:, 1], c[:, 0]) - half, 2 * half,
                 np.maximum(cd - r, 0.0))
        return segs, circs


def _rays(origins, directions) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(origins, dtype=np.float64).reshape(-1, 3), d.shape)
    return o, d


def _segment_hits(o, d, ray, a, e, z, pass_prob, kind, max_range):
    """Rays (origins o, unit directions d, (P, 3)) against vertical rectangles over segments a + u e."""
    ax, ay = a[:, 0] - o[:, 0], a[:, 1] - o[:, 1]
    denom = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]
    safe = np.where(denom != 0.0, denom, 1.0)
    t = (ax * e[:, 1] - ay * e[:, 0]) / safe
    u = (ax * d[:, 1] - ay * d[:, 0]) / safe
    h = o[:, 2] + t * d[:, 2]
    ok = (denom != 0.0) & (t > 1e-9) & (t <= max_range) & (u >= 0.0) & (u <= 1.0) & (h >= z[:, 0]) & (h <= z[:, 1])
    cos_inc = np.abs(denom) / np.hypot(e[:, 0], e[:, 1]).clip(1e-300)
    return ray[ok], t[ok], pass_prob[ok] * cos_inc[ok], kind[ok]


def _circle_hits(o, d, ray, c, r, z, pass_prob, kind, max_range):
    """Rays against vertical cylinders (centre c, radius r) between heights z (P, 2): the outer surface."""
    cx, cy = c[:, 0] - o[:, 0], c[:, 1] - o[:, 1]
    A = d[:, 0] ** 2 + d[:, 1] ** 2
    proj = d[:, 0] * cx + d[:, 1] * cy
    disc = proj**2 - A * (cx**2 + cy**2 - r**2)
    root = np.sqrt(np.maximum(disc, 0.0))
    t = (proj - root) / np.maximum(A, 1e-300)
    h = o[:, 2] + t * d[:, 2]
    ok = (disc >= 0.0) & (A > 0) & (proj > 0.0) & (t > 1e-9) & (t <= max_range) & (h >= z[:, 0]) & (h <= z[:, 1])
    cos_inc = root / np.maximum(r, 1e-300)
    return ray[ok], t[ok], pass_prob[ok] * cos_inc[ok], kind[ok]


def _resolve(hit_groups, n: int, rng: np.random.Generator | None) -> RayHits:
    """Nearest blocking hit per ray; a crossing of pass probability q > 0 blocks unless a draw < q.
    Crossings are drawn in order of (ray, range), so the draws do not depend on how pairs were culled."""
    ray = np.concatenate([h[0] for h in hit_groups])
    t = np.concatenate([h[1] for h in hit_groups])
    q = np.concatenate([h[2] for h in hit_groups])
    kind = np.concatenate([h[3] for h in hit_groups])
    order = np.lexsort((kind, t, ray))
    ray, t, q, kind = ray[order], t[order], q[order], kind[order]
    if rng is not None:
        porous = np.flatnonzero(q > 0.0)
        block = np.ones(ray.shape[0], dtype=bool)
        block[porous] = rng.random(porous.shape[0]) >= q[porous]
        ray, t, kind = ray[block], t[block], kind[block]
    ranges = np.full(n, np.inf)
    kinds = np.full(n, -1, dtype=np.int64)
    if ray.shape[0]:
        first = np.concatenate(([True], ray[1:] != ray[:-1]))
        ranges[ray[first]] = t[first]
        kinds[ray[first]] = kind[first]
    return RayHits(ranges, kinds)


# -- the house -----------------------------------------------------------------------------------------

_ROOF_KINDS = ("end_wall", "side_wall", "pillar")


def extrude_henhouse(house: Henhouse, params: House3DParams | None = None,
                     rng: np.random.Generator | None = None) -> World3D:
    """The 3D house of ``house``'s plan. rng: as :meth:`Henhouse.world` (draws the people's and birds'
    routes from it, the same draws as the 2D world); None: no movers."""
    p = params or House3DParams()
    world = house.world(rng) if rng is not None else house.static_world()
    kinds = list(world.kinds)

    def idx(name: str) -> int:
        if name not in kinds:
            kinds.append(name)
        return kinds.index(name)

    seg, sz, spass, skind = [], [], [], []

    def add(s, z0, z1, q, k):
        seg.append(s)
        sz.append((z0, z1))
        spass.append(q)
        skind.append(k)

    tier = (p.cage_height - p.tier_base) / p.tiers
    for s, q, k in zip(world.segments, world.segment_pass, world.segment_kind):
        name = world.kinds[k]
        if name in _ROOF_KINDS:
            add(s, 0.0, p.roof_height, q, k)
        elif name == "fan_guard":
            wall = idx("side_wall")
            add(s, 0.0, p.fan_bottom, 0.0, wall)
            add(s, p.fan_bottom, p.fan_top, q, k)
            add(s, p.fan_top, p.roof_height, 0.0, wall)
        elif name == "cage_face":
            trough = idx("tier_trough")
            z = 0.0
            for i in range(p.tiers):
                zb = p.tier_base + i * tier
                if zb > z:
                    add(s, z, zb, q, k)
                add(s, zb, zb + p.trough_height, 0.0, trough)
                z = zb + p.trough_height
            add(s, z, p.cage_height, q, k)
        else:
            add(s, 0.0, p.cage_height, q, k)
    cz = [(0.0, p.roof_height if world.kinds[k] in _ROOF_KINDS else p.cage_height) for k in world.circle_kind]
    heights = {"person": p.person_height, "bird": p.bird_height}
    # Hens in the cages: each on the floor of a tier (tiers taken in turn), a bird's height tall.
    for i, k in enumerate(world.circle_kind):
        if world.kinds[k] == "hen":
            z0 = p.tier_base + (i % p.tiers) * tier + p.trough_height
            cz[i] = (z0, min(z0 + p.bird_height, p.cage_height))
    mover_z = np.array([(0.0, heights.get(m.kind, p.cage_height)) for m in world.movers]).reshape(-1, 2)
    idx(FLOOR)
    idx(ROOF)
    return World3D(
        segments=np.array(seg, dtype=np.float64).reshape(-1, 4),
        segment_z=np.array(sz, dtype=np.float64).reshape(-1, 2),
        segment_pass=np.array(spass, dtype=np.float64),
        segment_kind=np.array(skind, dtype=np.int64),
        circles=world.circles.copy(),
        circle_z=np.array(cz, dtype=np.float64).reshape(-1, 2),
        circle_pass=world.circle_pass.copy(),
        circle_kind=world.circle_kind.copy(),
        kinds=tuple(kinds),
        roof_height=p.roof_height,
        roof_box=(0.0, 0.0, house.length, house.width),
        movers=world.movers,
        mover_z=mover_z,
    )
