"""Vectorized SE(2) pose math. A pose is ``(x, y, theta)``; arrays of poses have shape (..., 3)."""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle", "compose", "inverse", "relative", "transform_points", "as_pose"]


def as_pose(p) -> np.ndarray:
    """A copy of ``p`` as a float64 pose array (3,)."""
    return np.array(p, dtype=np.float64).reshape(3)


def wrap_angle(a):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def compose(a, b) -> np.ndarray:
    """a ⊕ b: pose b expressed in frame a, brought into a's parent frame."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    out[..., 1] = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    out[..., 2] = wrap_angle(a[..., 2] + b[..., 2])
    return out


def inverse(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    out = np.empty(a.shape)
    out[..., 0] = -c * a[..., 0] - s * a[..., 1]
    out[..., 1] = s * a[..., 0] - c * a[..., 1]
    out[..., 2] = wrap_angle(-a[..., 2])
    return out


def relative(a, b) -> np.ndarray:
    """a⁻¹ ⊕ b: pose b seen from pose a."""
    return compose(inverse(a), b)


def transform_points(pose, pts) -> np.ndarray:
    """Points (m, 2) in the frame of ``pose`` brought into its parent frame."""
    pose = np.asarray(pose, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.column_stack((pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]))
