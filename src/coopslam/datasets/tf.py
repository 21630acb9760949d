"""A small TF buffer: static and time-stamped 3D transforms between named frames, and chain look-ups.

A :class:`Transform` is a rigid motion ``p_parent = R @ p_child + t`` (the pose of the child frame in the
parent frame), built from a ROS ``geometry_msgs/Transform`` (quaternion ``x, y, z, w``). Transforms
compose like poses: ``a @ b`` maps frame-``b``-child coordinates into ``a``'s parent.

:class:`TfBuffer` keeps, per child frame, one parent: a static transform (``/tf_static``) or a history
of stamped transforms (``/tf``), stored in compact growing arrays. :meth:`TfBuffer.lookup` walks the
tree through the common ancestor, as tf2's ``lookupTransform(target, source, time)`` does, interpolating
dynamic links at the requested time (translation linearly, rotation by slerp). Look-ups outside a
dynamic link's history are allowed within ``tolerance`` seconds (the nearest transform is held) and
refused beyond it with :class:`TfError`.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import numpy as np

from ..rotation import matrix_to_quat, quat_slerp, quat_to_matrix, rpy_to_matrix

__all__ = ["Transform", "TfBuffer", "TfError", "normalize_frame"]


class TfError(LookupError):
    """A frame that is not in the buffer, frames that are not connected, or a time outside the data."""


@dataclass(frozen=True, eq=False)
class Transform:
    """Rigid 3D transform: ``rotation`` float64 (3, 3), ``translation`` float64 (3,)."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def identity() -> Transform:
        return Transform(np.eye(3), np.zeros(3))

    @staticmethod
    def from_quat(translation, quaternion) -> Transform:
        """From a translation ``(x, y, z)`` and a quaternion ``(x, y, z, w)``."""
        return Transform(quat_to_matrix(quaternion), np.array(translation, dtype=np.float64).reshape(3))

    @staticmethod
    def from_matrix(m) -> Transform:
        """From a homogeneous matrix (4, 4)."""
        m = np.asarray(m, dtype=np.float64)
        if m.shape != (4, 4):
            raise ValueError(f"expected a (4, 4) matrix, got {m.shape}")
        return Transform(m[:3, :3].copy(), m[:3, 3].copy())

    @staticmethod
    def from_planar(x: float, y: float, yaw: float, z: float = 0.0) -> Transform:
        c, s = math.cos(yaw), math.sin(yaw)
        return Transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([x, y, z], dtype=np.float64))

    @staticmethod
    def from_rpy(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> Transform:
        """From a translation and fixed-axis roll, pitch, yaw (``R = Rz(yaw) Ry(pitch) Rx(roll)``, as in ROS)."""
        return Transform(rpy_to_matrix(roll, pitch, yaw), np.array([x, y, z], dtype=np.float64))

    def matrix(self) -> np.ndarray:
        """Homogeneous matrix (4, 4)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def quaternion(self) -> np.ndarray:
        return matrix_to_quat(self.rotation)

    def __matmul__(self, other: Transform) -> Transform:
        return Transform(self.rotation @ other.rotation, self.rotation @ other.translation + self.translation)

    def inverse(self) -> Transform:
        rt = self.rotation.T
        return Transform(rt.copy(), -(rt @ self.translation))

    def apply(self, points) -> np.ndarray:
        """Points (n, 3) in the child frame, expressed in the parent frame: float64 (n, 3)."""
        p = np.asarray(points, dtype=np.float64)
        return p @ self.rotation.T + self.translation

    def yaw(self) -> float:
        """Heading of the child's x axis projected on the parent's x-y plane."""
        return math.atan2(self.rotation[1, 0], self.rotation[0, 0])

    def planar(self) -> np.ndarray:
        """SE(2) pose ``(x, y, yaw)`` of the child in the parent's x-y plane."""
        return np.array([self.translation[0], self.translation[1], self.yaw()])

    def tilt(self) -> float:
        """Angle (rad) between the child's z axis and the parent's z axis."""
        return math.acos(max(-1.0, min(1.0, float(self.rotation[2, 2]))))


class _History:
    """Stamped transforms of one child frame relative to its parent, in compact growing arrays."""

    __slots__ = ("parent", "_buf", "_arr", "rejected")

    def __init__(self, parent: str) -> None:
        self.parent = parent
        self._buf = array("d")  # stamp, tx, ty, tz, qx, qy, qz, qw per entry
        self._arr: np.ndarray | None = None
        self.rejected = 0

    def add(self, stamp: float, t, q) -> None:
        if self._buf and stamp < self._buf[-8]:
            self.rejected += 1  # out of order: kept history must be sorted
            return
        if self._buf and stamp == self._buf[-8]:
            del self._buf[-8:]  # same stamp again: the later one wins
        self._buf.extend((stamp, t[0], t[1], t[2], q[0], q[1], q[2], q[3]))
        self._arr = None

    @property
    def data(self) -> np.ndarray:
        if self._arr is None:
            self._arr = np.frombuffer(self._buf, dtype=np.float64).reshape(-1, 8)
        return self._arr

    def __len__(self) -> int:
        return len(self._buf) // 8

    def at(self, stamp: float, tolerance: float) -> Transform:
        d = self.data
        st = d[:, 0]
        k = int(np.searchsorted(st, stamp))
        if k == 0 or k == len(st):
            j = 0 if k == 0 else len(st) - 1
            if abs(st[j] - stamp) > tolerance:
                raise TfError(
                    f"no transform {self.parent} -> child at {stamp:.6f}: data covers {st[0]:.6f}..{st[-1]:.6f}"
                )
            return Transform.from_quat(d[j, 1:4], d[j, 4:8])
        t0, t1 = st[k - 1], st[k]
        u = (stamp - t0) / (t1 - t0)
        tr = d[k - 1, 1:4] + u * (d[k, 1:4] - d[k - 1, 1:4])
        return Transform.from_quat(tr, quat_slerp(d[k - 1, 4:8], d[k, 4:8], u))


class TfBuffer:
    """Static and dynamic transforms; ``lookup(target, source, stamp)`` maps source coordinates to target."""

    def __init__(self, tolerance: float = 0.5) -> None:
        self.tolerance = float(tolerance)
        self._static: dict[str, tuple[str, Transform]] = {}
        self._dynamic: dict[str, _History] = {}
        self.conflicts = 0  # transforms that gave a child a second parent (ignored)

    # -- filling ---------------------------------------------------------------------------------

    def _parent_of(self, child: str) -> str | None:
        if child in self._static:
            return self._static[child][0]
        h = self._dynamic.get(child)
        return h.parent if h is not None else None

    def _would_cycle(self, parent: str, child: str) -> bool:
        f: str | None = parent
        seen = 0
        while f is not None and seen < 10_000:
            if f == child:
                return True
            f = self._parent_of(f)
            seen += 1
        return False

    def set_static(self, parent: str, child: str, transform: Transform) -> bool:
        """Add or replace a static link; False (and counted in ``conflicts``) when it would give
        ``child`` a second parent or close a loop."""
        parent, child = normalize_frame(parent), normalize_frame(child)
        have = self._parent_of(child)
        if (have is not None and have != parent) or child in self._dynamic or self._would_cycle(parent, child):
            self.conflicts += 1
            return False
        self._static[child] = (parent, transform)
        return True

    def add_dynamic(self, parent: str, child: str, stamp: float, translation, quaternion) -> bool:
        """Append one stamped transform (``quaternion`` as ``x, y, z, w``); False when it conflicts
        with the tree (another parent, or ``child`` already static)."""
        parent, child = normalize_frame(parent), normalize_frame(child)
        h = self._dynamic.get(child)
        if h is None:
            if child in self._static or self._would_cycle(parent, child):
                self.conflicts += 1
                return False
            h = self._dynamic[child] = _History(parent)
        elif h.parent != parent:
            self.conflicts += 1
            return False
        h.add(float(stamp), translation, quaternion)
        return True

    # -- querying --------------------------------------------------------------------------------

    @property
    def frames(self) -> set[str]:
        out = set(self._static) | set(self._dynamic)
        out |= {p for p, _ in self._static.values()} | {h.parent for h in self._dynamic.values()}
        return out

    def is_static(self, child: str) -> bool:
        return normalize_frame(child) in self._static

    def parent(self, child: str) -> str | None:
        return self._parent_of(normalize_frame(child))

    def children(self, parent: str) -> list[str]:
        parent = normalize_frame(parent)
        out = [c for c, (p, _) in self._static.items() if p == parent]
        out += [c for c, h in self._dynamic.items() if h.parent == parent]
        return sorted(out)

    def dynamic_children(self, parent: str) -> list[str]:
        parent = normalize_frame(parent)
        return sorted(c for c, h in self._dynamic.items() if h.parent == parent)

    def history(self, child: str) -> np.ndarray:
        """float64 (k, 8) rows ``stamp, tx, ty, tz, qx, qy, qz, qw`` of a dynamic link (empty if none)."""
        h = self._dynamic.get(normalize_frame(child))
        return h.data if h is not None else np.zeros((0, 8))

    def _chain(self, frame: str) -> list[str]:
        out = [frame]
        seen = {frame}
        while (p := self._parent_of(out[-1])) is not None:
            if p in seen:
                raise TfError(f"TF loop through {p!r}")
            out.append(p)
            seen.add(p)
        return out

    def _to_ancestor(self, chain: list[str], upto: int, stamp: float | None) -> Transform:
        """Pose of chain[0] in chain[upto]."""
        acc = Transform.identity()
        for child in chain[:upto]:
            acc = self._link(child, stamp) @ acc
        return acc

    def _link(self, child: str, stamp: float | None) -> Transform:
        if child in self._static:
            return self._static[child][1]
        h = self._dynamic[child]
        if stamp is None:
            d = h.data
            return Transform.from_quat(d[0, 1:4], d[0, 4:8])
        try:
            return h.at(stamp, self.tolerance)
        except TfError as err:
            raise TfError(str(err).replace("child", repr(child))) from None

    def can_transform(self, target: str, source: str) -> bool:
        target, source = normalize_frame(target), normalize_frame(source)
        if target == source:
            return True
        known = self.frames
        if target not in known or source not in known:
            return False
        return self._chain(target)[-1] == self._chain(source)[-1]

    def lookup(self, target: str, source: str, stamp: float | None = None) -> Transform:
        """Transform taking coordinates in ``source`` to ``target`` (the pose of ``source`` in ``target``)
        at ``stamp`` seconds; ``stamp=None`` takes each dynamic link's first transform."""
        target, source = normalize_frame(target), normalize_frame(source)
        if target == source:
            return Transform.identity()
        known = self.frames
        for f in (target, source):
            if f not in known:
                raise TfError(f"frame {f!r} is not in TF (known: {', '.join(sorted(known)) or 'none'})")
        ct, cs = self._chain(target), self._chain(source)
        common = next((f for f in cs if f in set(ct)), None)
        if common is None:
            raise TfError(f"frames {target!r} and {source!r} are not connected in TF")
        root_s = self._to_ancestor(cs, cs.index(common), stamp)
        root_t = self._to_ancestor(ct, ct.index(common), stamp)
        return root_t.inverse() @ root_s


def normalize_frame(frame: str) -> str:
    """A frame id as tf2 writes it, without the leading slash that ROS 1 tf allowed."""
    return frame[1:] if frame.startswith("/") else frame
