"""Planar worlds for simulation and a vectorized ray caster.

A :class:`World` holds line segments (walls, panels, wire-mesh faces), circles (pillars, posts) and
circles that move (people, loose birds). Every primitive has a *pass probability*: 0 for solid
surfaces, ``p`` for wire mesh. A beam crossing a mesh at incidence angle φ (from the surface normal)
passes with probability ``p · cos φ`` (at grazing angles the wires close up) and then goes on to the
next surface; each crossing is an independent draw. Without a random generator every surface is
solid, which is what geometry queries (truth lines, clearance) want.

Two casters give the same geometry: :meth:`World.cast_scan` for a regular fan of beams bins each
primitive's angular span onto the beam indices it covers (cost ~ beam/primitive pairs that really
intersect), :meth:`World.cast_rays` tests every ray against every primitive (the reference twin).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..se2 import wrap_angle

__all__ = ["Mover", "World", "WorldBuilder", "RayHits"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class Mover:
    """A circle going round a closed polyline at constant speed.

    waypoints: float64 (k, 2), the loop (the last point joins the first). A loop ``[a, b]`` walks
    back and forth between a and b. phase: metres along the loop at time 0.
    """

    waypoints: np.ndarray
    speed: float
    radius: float
    kind: str
    phase: float = 0.0

    def position(self, t: float) -> np.ndarray:
        """Centre (x, y) at time ``t`` seconds, float64 (2,)."""
        w = np.asarray(self.waypoints, dtype=np.float64)
        loop = np.vstack((w, w[:1]))
        seg = np.hypot(*np.diff(loop, axis=0).T)
        total = float(seg.sum())
        if total <= 0.0:
            return w[0].copy()
        s = (self.phase + self.speed * t) % total
        cum = np.concatenate(([0.0], np.cumsum(seg)))
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        f = (s - cum[i]) / seg[i] if seg[i] > 0 else 0.0
        return loop[i] + f * (loop[i + 1] - loop[i])


@dataclass(frozen=True, eq=False)
class RayHits:
    """Result of a cast. ranges: float64 (n,), inf where nothing is hit within range.
    kind: int64 (n,), index into ``World.kinds`` of what was hit, -1 for nothing."""

    ranges: np.ndarray
    kind: np.ndarray


@dataclass(frozen=True, eq=False)
class World:
    """Static primitives as arrays plus moving circles.

    segments: float64 (N, 4) as x0 y0 x1 y1; segment_pass: float64 (N,); segment_kind: int64 (N,).
    circles: float64 (M, 3) as x y r; circle_pass: float64 (M,); circle_kind: int64 (M,).
    kinds: the names the kind indices refer to. movers: moving circles (left out when no time is given).
    """

    segments: np.ndarray
    segment_pass: np.ndarray
    segment_kind: np.ndarray
    circles: np.ndarray
    circle_pass: np.ndarray
    circle_kind: np.ndarray
    kinds: tuple[str, ...]
    movers: tuple[Mover, ...] = ()

    def kind_index(self, name: str) -> int:
        return self.kinds.index(name)

    def _circles_at(self, time: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if time is None or not self.movers:
            return self.circles, self.circle_pass, self.circle_kind
        moving = np.array([[*m.position(time), m.radius] for m in self.movers])
        kinds = np.array([self.kinds.index(m.kind) for m in self.movers], dtype=np.int64)
        return (
            np.vstack((self.circles, moving)),
            np.concatenate((self.circle_pass, np.zeros(len(self.movers)))),
            np.concatenate((self.circle_kind, kinds)),
        )

    def _near(self, o: np.ndarray, max_range: float, time: float | None):
        """Primitives that come within max_range of o, relative to o."""
        seg = self.segments
        a, b = seg[:, :2] - o, seg[:, 2:] - o
        e = b - a
        ee = np.einsum("ij,ij->i", e, e)
        u = np.clip(-np.einsum("ij,ij->i", a, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        dist = np.hypot(a[:, 0] + u * e[:, 0], a[:, 1] + u * e[:, 1])
        ks = np.flatnonzero(dist <= max_range)
        circ, cpass, ckind = self._circles_at(time)
        c = circ[:, :2] - o
        cd = np.hypot(c[:, 0], c[:, 1])
        # A circle around the origin (a bird under the robot) is not seen.
        kc = np.flatnonzero((cd - circ[:, 2] <= max_range) & (cd > circ[:, 2]))
        segs = (a[ks], e[ks], self.segment_pass[ks], self.segment_kind[ks])
        circs = (c[kc], circ[kc, 2], cpass[kc], ckind[kc])
        return segs, circs

    def cast_scan(
        self,
        origin,
        angle_min: float,
        angle_increment: float,
        n_beams: int,
        max_range: float,
        *,
        time: float | None = None,
        rng: np.random.Generator | None = None,
    ) -> RayHits:
        """Cast a fan of beams ``angle_min + i * angle_increment`` (world-frame radians) from ``origin``.

        time: seconds, places the movers (None: left out). rng: draws the mesh crossings (None: all solid).
        The increment must divide 2π a whole number of times (else the reference caster is used).
        """
        o = np.asarray(origin, dtype=np.float64).reshape(2)
        n_full = TWO_PI / angle_increment
        if angle_increment <= 0 or abs(n_full - round(n_full)) > 1e-6 or n_beams > round(n_full):
            angles = angle_min + angle_increment * np.arange(n_beams)
            return self.cast_rays(o, angles, max_range, time=time, rng=rng)
        n_full = int(round(n_full))
        (a, e, spass, skind), (c, cr, cpass, ckind) = self._near(o, max_range, time)

        # Segments: angular span of each as seen from o, then the beam indices inside it.
        aa = np.arctan2(a[:, 1], a[:, 0])
        ab = np.arctan2(a[:, 1] + e[:, 1], a[:, 0] + e[:, 0])
        d = wrap_angle(ab - aa)
        seg_lo, seg_w = np.where(d >= 0, aa, ab), np.abs(d)
        # Circles: centre direction ± the half angle they subtend.
        cd = np.hypot(c[:, 0], c[:, 1])
        half = np.arcsin(np.clip(cr / cd, 0.0, 1.0))
        circ_lo, circ_w = np.arctan2(c[:, 1], c[:, 0]) - half, 2.0 * half

        def pairs(lo, width):
            rel = (lo - angle_min) % TWO_PI
            k0 = np.floor(rel / angle_increment).astype(np.int64) - 1
            k1 = np.ceil((rel + width) / angle_increment).astype(np.int64) + 1
            count = np.maximum(k1 - k0 + 1, 0)
            owner = np.repeat(np.arange(lo.shape[0]), count)
            start = np.repeat(np.cumsum(count) - count, count)
            k = np.repeat(k0, count) + (np.arange(owner.shape[0]) - start)
            beam = k % n_full
            keep = beam < n_beams
            return owner[keep], beam[keep]

        sj, sb = pairs(seg_lo, seg_w)
        cj, cb = pairs(circ_lo, circ_w)
        theta = angle_min + angle_increment * np.arange(n_beams)
        dirs = np.column_stack((np.cos(theta), np.sin(theta)))
        hits = (
            _segment_hits(dirs[sb], sb, a[sj], e[sj], spass[sj], skind[sj], max_range),
            _circle_hits(dirs[cb], cb, c[cj], cr[cj], cpass[cj], ckind[cj], max_range),
        )
        return _resolve(hits, n_beams, rng)

    def cast_rays(
        self,
        origin,
        angles,
        max_range: float,
        *,
        time: float | None = None,
        rng: np.random.Generator | None = None,
    ) -> RayHits:
        """Cast rays at any world-frame ``angles`` (n,) from ``origin``: every ray against every primitive."""
        o = np.asarray(origin, dtype=np.float64).reshape(2)
        angles = np.asarray(angles, dtype=np.float64).reshape(-1)
        n = angles.shape[0]
        (a, e, spass, skind), (c, cr, cpass, ckind) = self._near(o, max_range, time)
        dirs = np.column_stack((np.cos(angles), np.sin(angles)))
        sb, sj = np.divmod(np.arange(n * a.shape[0]), max(a.shape[0], 1))
        cb, cj = np.divmod(np.arange(n * c.shape[0]), max(c.shape[0], 1))
        hits = (
            _segment_hits(dirs[sb], sb, a[sj], e[sj], spass[sj], skind[sj], max_range),
            _circle_hits(dirs[cb], cb, c[cj], cr[cj], cpass[cj], ckind[cj], max_range),
        )
        return _resolve(hits, n, rng)


def _segment_hits(d, beam, a, e, pass_prob, kind, max_range):
    """Intersections of rays (unit directions d (P, 2), from the origin) with segments a + u e, u ∈ [0, 1]."""
    denom = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]
    safe = np.where(denom != 0.0, denom, 1.0)
    t = (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / safe
    u = (a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]) / safe
    ok = (denom != 0.0) & (t > 1e-9) & (t <= max_range) & (u >= 0.0) & (u <= 1.0)
    cos_inc = np.abs(denom) / np.hypot(e[:, 0], e[:, 1]).clip(1e-300)
    return beam[ok], t[ok], pass_prob[ok] * cos_inc[ok], kind[ok]


def _circle_hits(d, beam, c, r, pass_prob, kind, max_range):
    """First intersections of rays (unit directions d (P, 2), from the origin) with circles (c, r)."""
    proj = d[:, 0] * c[:, 0] + d[:, 1] * c[:, 1]
    perp2 = c[:, 0] ** 2 + c[:, 1] ** 2 - proj**2
    inside = r**2 - perp2
    root = np.sqrt(np.maximum(inside, 0.0))
    t = proj - root
    ok = (inside >= 0.0) & (proj > 0.0) & (t > 1e-9) & (t <= max_range)
    cos_inc = root / np.maximum(r, 1e-300)
    return beam[ok], t[ok], pass_prob[ok] * cos_inc[ok], kind[ok]


def _resolve(hit_groups, n: int, rng: np.random.Generator | None) -> RayHits:
    """Nearest blocking hit per beam. A crossing with pass probability q > 0 blocks unless a draw < q."""
    beam = np.concatenate([h[0] for h in hit_groups])
    t = np.concatenate([h[1] for h in hit_groups])
    q = np.concatenate([h[2] for h in hit_groups])
    kind = np.concatenate([h[3] for h in hit_groups])
    if rng is not None:
        porous = np.flatnonzero(q > 0.0)
        block = np.ones(beam.shape[0], dtype=bool)
        block[porous] = rng.random(porous.shape[0]) >= q[porous]
        beam, t, kind = beam[block], t[block], kind[block]
    ranges = np.full(n, np.inf)
    kinds = np.full(n, -1, dtype=np.int64)
    if beam.shape[0]:
        order = np.lexsort((t, beam))
        b = beam[order]
        first = np.concatenate(([True], b[1:] != b[:-1]))
        ranges[b[first]] = t[order][first]
        kinds[b[first]] = kind[order][first]
    return RayHits(ranges, kinds)


@dataclass
class WorldBuilder:
    """Collects primitives, then :meth:`build` freezes them into a :class:`World`."""

    _segments: list[tuple[float, float, float, float]] = field(default_factory=list)
    _segment_pass: list[float] = field(default_factory=list)
    _segment_kind: list[str] = field(default_factory=list)
    _circles: list[tuple[float, float, float]] = field(default_factory=list)
    _circle_pass: list[float] = field(default_factory=list)
    _circle_kind: list[str] = field(default_factory=list)
    _movers: list[Mover] = field(default_factory=list)

    def segment(self, p0, p1, kind: str, pass_prob: float = 0.0) -> WorldBuilder:
        if not 0.0 <= pass_prob < 1.0:
            raise ValueError(f"pass probability must be in [0, 1), got {pass_prob}")
        (x0, y0), (x1, y1) = p0, p1
        self._segments.append((float(x0), float(y0), float(x1), float(y1)))
        self._segment_pass.append(float(pass_prob))
        self._segment_kind.append(kind)
        return self

    def polyline(self, points, kind: str, pass_prob: float = 0.0, closed: bool = False) -> WorldBuilder:
        pts = [tuple(p) for p in points]
        if closed:
            pts.append(pts[0])
        for p0, p1 in zip(pts[:-1], pts[1:]):
            self.segment(p0, p1, kind, pass_prob)
        return self

    def circle(self, centre, radius: float, kind: str, pass_prob: float = 0.0) -> WorldBuilder:
        if radius <= 0:
            raise ValueError(f"circle radius must be positive, got {radius}")
        self._circles.append((float(centre[0]), float(centre[1]), float(radius)))
        self._circle_pass.append(float(pass_prob))
        self._circle_kind.append(kind)
        return self

    def mover(self, mover: Mover) -> WorldBuilder:
        self._movers.append(mover)
        return self

    def build(self) -> World:
        kinds = tuple(dict.fromkeys([*self._segment_kind, *self._circle_kind, *(m.kind for m in self._movers)]))
        index = {k: i for i, k in enumerate(kinds)}
        return World(
            segments=np.array(self._segments, dtype=np.float64).reshape(-1, 4),
            segment_pass=np.array(self._segment_pass, dtype=np.float64),
            segment_kind=np.array([index[k] for k in self._segment_kind], dtype=np.int64),
            circles=np.array(self._circles, dtype=np.float64).reshape(-1, 3),
            circle_pass=np.array(self._circle_pass, dtype=np.float64),
            circle_kind=np.array([index[k] for k in self._circle_kind], dtype=np.int64),
            kinds=kinds,
            movers=tuple(self._movers),
        )
