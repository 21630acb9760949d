"""Wheel odometry from true motion (see :class:`~coopslam.sim.params.OdometryParams`)."""

from __future__ import annotations

import numpy as np

from ..se2 import compose, relative
from .params import OdometryParams

__all__ = ["simulate_odometry", "odometry_increments"]


def odometry_increments(true_steps: np.ndarray, params: OdometryParams, rng: np.random.Generator) -> np.ndarray:
    """Measured increments (n, 3) for true robot-frame increments ``true_steps`` (n, 3).

    The translation (dx, dy) is scaled by ``1 + scale_error + ε``, ε ~ N(0, trans_noise / √d) (so the
    added length has σ = trans_noise · √d); the heading change gains ``heading_drift · d`` plus
    N(0, heading_noise · √d + turn_noise · |Δθ|). Two draws per step, translation first."""
    steps = np.asarray(true_steps, dtype=np.float64)
    d = np.hypot(steps[:, 0], steps[:, 1])
    noise = rng.standard_normal((steps.shape[0], 2))
    root = np.sqrt(d)
    rel_trans = params.scale_error + noise[:, 0] * params.trans_noise / np.where(root > 0, root, 1.0)
    sigma_rot = np.deg2rad(params.heading_noise_deg) * root + params.turn_noise * np.abs(steps[:, 2])
    out = steps.copy()
    out[:, :2] *= (1.0 + np.where(d > 0, rel_trans, 0.0))[:, None]
    out[:, 2] += np.deg2rad(params.heading_drift_deg_per_m) * d + sigma_rot * noise[:, 1]
    return out


def simulate_odometry(true_poses: np.ndarray, params: OdometryParams, rng: np.random.Generator) -> np.ndarray:
    """Odometry poses (n, 3) for true poses (n, 3): starts at the first true pose and integrates the
    measured increments of :func:`odometry_increments`."""
    poses = np.asarray(true_poses, dtype=np.float64)
    steps = relative(poses[:-1], poses[1:])
    meas = odometry_increments(steps, params, rng)
    out = np.empty_like(poses)
    out[0] = poses[0]
    for i, m in enumerate(meas):
        out[i + 1] = compose(out[i], m)
    return out
