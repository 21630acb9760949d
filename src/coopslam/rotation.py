"""Rotations and their quaternions ``(x, y, z, w)``, as ROS messages carry them: matrix <-> quaternion,
spherical interpolation, roll-pitch-yaw, and the planar case, a yaw about z <-> its quaternion.

Plain math rather than ``scipy.spatial.transform.Rotation``: the simulator's bags and the TUM files are
written from these values, and Rotation's matrices and quaternions differ from them in the last bits.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["quat_to_matrix", "matrix_to_quat", "quat_slerp", "rpy_to_matrix", "yaw_to_quaternion",
           "quaternion_to_yaw"]


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix (3, 3) of the quaternion ``(x, y, z, w)`` (normalised first)."""
    x, y, z, w = (float(v) for v in q)
    n = x * x + y * y + z * z + w * w
    if not (n > 1e-12 and math.isfinite(n)):
        raise ValueError(f"not a rotation quaternion: {(x, y, z, w)}")
    s = 2.0 / n
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    return np.array(
        [
            [1.0 - yy - zz, xy - wz, xz + wy],
            [xy + wz, 1.0 - xx - zz, yz - wx],
            [xz - wy, yz + wx, 1.0 - xx - yy],
        ]
    )


def matrix_to_quat(r) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix (3, 3)."""
    m = np.asarray(r, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2.0
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2.0
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2.0
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q)
    out /= np.linalg.norm(out)
    return -out if out[3] < 0 else out


def quat_slerp(q0, q1, u: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions ``(x, y, z, w)``, ``u`` in [0, 1], shortest arc."""
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    d = float(a @ b)
    if d < 0.0:
        b, d = -b, -d
    if d > 0.9995:
        out = a + u * (b - a)
        return out / np.linalg.norm(out)
    th = math.acos(min(d, 1.0))
    s = math.sin(th)
    return (math.sin((1.0 - u) * th) / s) * a + (math.sin(u * th) / s) * b


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix (3, 3) of fixed-axis roll, pitch, yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, as in ROS."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def yaw_to_quaternion(yaw) -> np.ndarray:
    """Quaternions (x, y, z, w) of rotations by ``yaw`` about z: float64 (..., 4) for yaw (...,)."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zero = np.zeros_like(half)
    return np.stack((zero, zero, np.sin(half), np.cos(half)), axis=-1)


def quaternion_to_yaw(q) -> np.ndarray:
    """Yaw of quaternions (x, y, z, w) (..., 4), any scale: the heading of the rotated x axis projected on
    the x-y plane, ``atan2(2(wz + xy), w² + x² - y² - z²)``; float64 (...,) in [-pi, pi]."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)
