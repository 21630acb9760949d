"""A Livox Mid-360-like lidar: a non-repetitive scan pattern and one frame of points from a 3D world.

Pattern (lidar frame, x forward, z up): ``lines`` laser lines share the frame's points round-robin;
point ``k`` of the sensor's life is measured at ``τ_k = k · frame_time / points_per_frame`` within its
frame. Each line turns once per ``frame_time`` round the z axis (the lines 360°/lines apart) while its
elevation sweeps up and down the vertical field of view as a triangle wave whose frequency is an
irrational multiple of the turn rate (:data:`SWEEPS_PER_TURN`), so consecutive frames interleave and the
pattern never repeats: coverage grows with integration time, like the Mid-360's rosette.

Frame: the points measured over ``[stamp, stamp + frame_time)``, each from the sensor pose at its own
time (no de-skew: that is the reader's job), in the lidar frame at that time. Range noise, window and
dropouts come from :class:`~coopslam.sim.params.SensorParams`; no-returns are left out of the frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..rotation import rpy_to_matrix
from .params import SensorParams
from .world3d import World3D

__all__ = ["Mid360Params", "Frame", "pattern", "extrinsic_matrix", "scan_frame", "SWEEPS_PER_TURN", "REFLECTIVITY"]

SWEEPS_PER_TURN = 360.0 / ((1.0 + 5.0**0.5) / 2.0)  # vertical sweeps per turn of a line: 222.49...

# Reflectivity (0-255) written per point, by what was hit.
REFLECTIVITY = {"end_wall": 90, "side_wall": 90, "roof": 70, "floor": 25, "cage_face": 40, "tier_trough": 120,
                "row_end": 100, "partition": 60, "divider": 40, "post": 150, "pillar": 110, "fan_guard": 30,
                "feed_trough": 120, "person": 50, "bird": 20}


class Mid360Params(BaseModel):
    """The lidar's pattern and mount; the rate, range window, noise and dropouts are the 2D sensor's
    (``SensorParams``: one frame per scan, mounted at its ``offset`` x, y, yaw)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    points_per_frame: int = Field(20000, ge=16, le=1_000_000)
    frame_time: float = Field(0.1, gt=0, description="seconds of points in one frame")
    fov_down_deg: float = Field(-7.0, ge=-90, lt=90)
    fov_up_deg: float = Field(52.0, gt=-90, le=90)
    lines: int = Field(4, ge=1, le=64)
    mount_height: float = Field(0.3, gt=0, description="lidar origin above the floor")
    pitch_deg: float = Field(2.0, ge=-30, le=30, description="REP-103 pitch of the mount: positive looks down")
    roll_deg: float = Field(0.0, ge=-30, le=30)

    @model_validator(mode="after")
    def _fov(self) -> Mid360Params:
        if self.fov_down_deg >= self.fov_up_deg:
            raise ValueError("fov_down_deg must be below fov_up_deg")
        return self


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame, lidar frame. xyz: float32 (n, 3); offset_ns: uint32 (n,) from the stamp;
    reflectivity, line: uint8 (n,). rays: the number of points sent (returns and no-returns)."""

    xyz: np.ndarray
    offset_ns: np.ndarray
    reflectivity: np.ndarray
    line: np.ndarray
    rays: int

    def __len__(self) -> int:
        return int(self.xyz.shape[0])


def pattern(params: Mid360Params, frame_index: int, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directions of frame ``frame_index`` (frames ``period`` seconds apart): unit vectors (n, 3) in the
    lidar frame, offsets from the frame's stamp (n,) seconds, line numbers (n,) uint8."""
    n = params.points_per_frame
    dt = params.frame_time / n
    k = np.arange(n)
    offsets = k * dt
    line = (k % params.lines).astype(np.uint8)
    turns = offsets / params.frame_time + line / params.lines  # per line: one turn per frame
    # Absolute sensor time of each point in units of frame_time (the pattern runs on across frames).
    tau = (frame_index * period + offsets) / params.frame_time
    u = (tau * SWEEPS_PER_TURN + line * (1.0 / params.lines + 0.137)) % 1.0
    tri = 1.0 - np.abs(2.0 * u - 1.0)  # 0..1..0
    lo, hi = np.deg2rad(params.fov_down_deg), np.deg2rad(params.fov_up_deg)
    el = lo + (hi - lo) * tri
    az = 2.0 * np.pi * (turns % 1.0) - np.pi
    c = np.cos(el)
    dirs = np.column_stack((c * np.cos(az), c * np.sin(az), np.sin(el)))
    return dirs, offsets, line


def extrinsic_matrix(params: Mid360Params, sensor: SensorParams) -> np.ndarray:
    """Pose of the lidar in the robot base frame (base frame on the floor), (4, 4)."""
    x, y, yaw = sensor.offset
    m = np.eye(4)
    m[:3, :3] = rpy_to_matrix(np.deg2rad(params.roll_deg), np.deg2rad(params.pitch_deg), float(yaw))
    m[:3, 3] = (x, y, params.mount_height)
    return m


def scan_frame(world: World3D, poses: np.ndarray, directions: np.ndarray, offsets: np.ndarray, line: np.ndarray,
               extrinsic: np.ndarray, sensor: SensorParams, time: float, rng: np.random.Generator) -> Frame:
    """One frame from robot poses (n, 3) (x, y, yaw on the floor, one per point at its time) and the
    pattern's ``directions``, ``offsets`` and ``line`` (see :func:`pattern`). time: seconds, places the
    movers. Draws from ``rng``: the mesh crossings, the range noise, the dropouts."""
    n = directions.shape[0]
    rot, trans = extrinsic[:3, :3], extrinsic[:3, 3]
    d_base = directions @ rot.T
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    d_world = np.column_stack((c * d_base[:, 0] - s * d_base[:, 1], s * d_base[:, 0] + c * d_base[:, 1], d_base[:, 2]))
    origin = np.column_stack((poses[:, 0] + c * trans[0] - s * trans[1], poses[:, 1] + s * trans[0] + c * trans[1],
                              np.full(n, trans[2])))
    hits = world.cast(origin, d_world, sensor.range_max, time=time, rng=rng)
    r = hits.ranges + sensor.range_noise * rng.standard_normal(n)
    drop = rng.random(n) < sensor.dropout
    keep = np.isfinite(hits.ranges) & (r >= sensor.range_min) & (r < sensor.range_max) & ~drop
    refl_table = np.array([REFLECTIVITY.get(k, 50) for k in world.kinds], dtype=np.uint8)
    xyz = (directions[keep] * r[keep, None]).astype(np.float32)
    return Frame(
        xyz=xyz,
        offset_ns=np.rint(offsets[keep] * 1e9).astype(np.uint32),
        reflectivity=refl_table[hits.kind[keep]],
        line=line[keep].astype(np.uint8),
        rays=n,
    )
