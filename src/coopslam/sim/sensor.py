"""A Livox Mid-360 seen as a 2D scan (see :class:`~coopslam.sim.params.SensorParams`)."""

from __future__ import annotations

import numpy as np

from ..se2 import compose
from .params import SensorParams
from .world import World

__all__ = ["ANGLE_MIN", "scan_ranges"]

# Beam 0 points backwards; beam i at ANGLE_MIN + i * resolution in the laser frame.
ANGLE_MIN = -np.pi


def scan_ranges(
    world: World, robot_pose, sensor: SensorParams, time: float, rng: np.random.Generator,
    *, angle_min: float = ANGLE_MIN,
) -> np.ndarray:
    """One scan from the laser on a robot at ``robot_pose`` (x, y, theta): ranges float64 (n_beams,),
    beam i at ``angle_min + i * resolution`` in the laser frame.

    The true ranges get Gaussian noise; no-returns are range_max (nothing in range) or 0 (a dropout,
    or closer than range_min). Draws from ``rng``: the mesh crossings, the noise, the dropouts."""
    laser = compose(np.asarray(robot_pose, dtype=np.float64), np.asarray(sensor.offset, dtype=np.float64))
    inc = np.deg2rad(sensor.angular_resolution_deg)
    n = sensor.n_beams
    hits = world.cast_scan(laser[:2], laser[2] + angle_min, inc, n, sensor.range_max, time=time, rng=rng)
    r = hits.ranges + sensor.range_noise * rng.standard_normal(n)
    drop = rng.random(n) < sensor.dropout
    out = np.where(np.isfinite(hits.ranges) & (r < sensor.range_max), r, sensor.range_max)
    out[(out < sensor.range_min) | drop] = 0.0
    return out
