"""Parameters of the building simulation (:mod:`coopslam.sim.building`): an office floor whose ring
corridor is one long loop, a planar laser scanner and wheel odometry that drifts. One immutable,
validated section per part, gathered in :class:`BuildingParams`; unknown keys are rejected. Lengths
in metres, angles in degrees where the name says ``_deg``, rates in Hz.
``BuildingParams.preset("office" | "large" | "tiny")`` gives the sizes of :data:`BUILDING_SIZES`."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .params import OdometryParams, SensorParams

__all__ = [
    "BuildingLayoutParams",
    "LaserParams",
    "BuildingPathParams",
    "BuildingParams",
    "BUILDING_SIZES",
    "PLANS",
]

PLANS = ("ring", "eight")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class BuildingLayoutParams(_Section):
    """A block of rooms with a corridor all round it, inside the outer walls (x along the block).

    plan ``ring``: one block, the corridor a single loop. ``eight``: a cross corridor through the
    middle of the block joins the two long corridors, so the floor has two loops that share it (a
    figure eight) and two junctions where a map can fold. Every room has a door onto the corridor;
    ``open_doors`` of them stand open (spread evenly), the others are shut, a shallow recess in the wall.
    Off the outer walls: alcoves, dead-end side corridors (junctions on the loop) and pilasters."""

    plan: Literal["ring", "eight"] = Field("ring", description="ring: one loop; eight: a cross corridor too")
    block_length: float = Field(54.0, ge=4.0, le=200.0, description="the block of rooms along x")
    block_width: float = Field(14.0, ge=4.0, le=100.0, description="the block of rooms along y")
    corridor_width: float = Field(2.0, ge=1.2, le=4.0, description="wall to wall, for every corridor")
    room_width: float = Field(6.0, ge=2.0, le=20.0, description="widest room along the corridor (rooms split the block evenly)")
    door_width: float = Field(0.9, ge=0.6, le=2.0)
    open_doors: float = Field(0.3, ge=0.0, le=1.0, description="share of the doors standing open")
    door_recess: float = Field(0.02, ge=0.0, le=0.3, description="how far a shut door sits back from the wall")
    alcoves: int = Field(2, ge=0, le=8, description="recesses in each long outer wall")
    alcove_width: float = Field(2.0, gt=0.0, le=6.0)
    alcove_depth: float = Field(0.8, gt=0.0, le=3.0)
    side_corridors: int = Field(2, ge=0, le=4, description="dead ends off the outer walls: south, north, east, west")
    side_corridor_length: float = Field(6.0, gt=0.0, le=30.0)
    pilaster_spacing: float = Field(12.0, ge=0.0, description="wall columns along the long outer walls (0: none)")
    pilaster_width: float = Field(0.4, gt=0.0, le=1.5)
    pilaster_depth: float = Field(0.15, gt=0.0, le=0.5, description="how far a pilaster stands into the corridor")

    @property
    def outer_length(self) -> float:
        """Inner faces of the outer walls, along x."""
        return self.block_length + 2.0 * self.corridor_width

    @property
    def outer_width(self) -> float:
        return self.block_width + 2.0 * self.corridor_width

    @property
    def loop_length(self) -> float:
        """The ring corridor's centre line, once round (before the route rounds its corners)."""
        return 2.0 * (self.outer_length - self.corridor_width) + 2.0 * (self.outer_width - self.corridor_width)

    @model_validator(mode="after")
    def _fits(self) -> BuildingLayoutParams:
        w = self.corridor_width
        if self.door_width + 0.6 > self.room_width:
            raise ValueError(f"a door of {self.door_width} m needs rooms of {self.door_width + 0.6} m")
        if self.block_width / 2.0 < 2.0:
            raise ValueError("the block is too narrow for two rows of rooms (block_width >= 4)")
        if self.plan == "eight" and (self.block_length - w) / 2.0 < self.room_width / 2.0 + 0.6:
            raise ValueError(f"block_length {self.block_length} m leaves no rooms beside the cross corridor")
        if 2.0 * self.pilaster_depth > 0.5 * w:
            raise ValueError("pilasters fill the corridor")
        if self.pilaster_spacing and self.pilaster_spacing < 2.0 * self.pilaster_width:
            raise ValueError("pilaster_spacing is below two pilaster widths")
        if self.side_corridors and self.outer_width - 2.0 * w < w + 1.0:
            raise ValueError("the short outer walls leave no room for a side corridor")
        return self


class LaserParams(SensorParams):
    """A planar laser scanner (by default as a SICK LMS200 of the Freiburg logs: 180°, 0.5°; a Hokuyo
    UTM-30LX is 270°): a fan of ``fov_deg`` centred on the robot's heading, one beam every
    ``angular_resolution_deg`` from edge to edge. No-returns as for
    :class:`~coopslam.sim.params.SensorParams`: nothing within range_max → range_max; a dropout or a
    hit closer than range_min → 0."""

    fov_deg: float = Field(180.0, gt=0.0, le=360.0, description="field of view, centred ahead")
    range_min: float = Field(0.05, ge=0)
    range_max: float = Field(30.0, gt=0, le=100.0)
    range_noise: float = Field(0.015, ge=0, le=0.1, description="standard deviation, m")
    dropout: float = Field(0.005, ge=0, lt=1, description="chance a beam returns nothing")
    offset: tuple[float, float, float] = Field((0.2, 0.0, 0.0), description="laser pose on the robot (x, y, yaw rad)")

    @model_validator(mode="after")
    def _whole_fan(self) -> LaserParams:
        steps = self.fov_deg / self.angular_resolution_deg
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"angular_resolution_deg {self.angular_resolution_deg} does not divide fov_deg {self.fov_deg}"
            )
        return self

    @property
    def full_turn(self) -> bool:
        return abs(self.fov_deg - 360.0) < 1e-9

    @property
    def n_beams(self) -> int:
        steps = int(round(self.fov_deg / self.angular_resolution_deg))
        return steps if self.full_turn else steps + 1

    @property
    def angle_min(self) -> float:
        """Beam 0's direction in the laser frame, radians (a full turn starts backwards, as the Mid-360)."""
        return -math.pi if self.full_turn else -0.5 * math.radians(self.fov_deg)


class BuildingPathParams(_Section):
    """The robot's route: along the middle of the corridors, anticlockwise round the ring, starting
    ``start_at`` of the way along the south corridor. After ``laps`` times round it drives on
    ``overlap`` metres past the start (plan ``ring``), or first turns up the cross corridor and round
    the west loop back to the start, then drives on ``overlap`` metres (plan ``eight``)."""

    speed: float = Field(0.5, gt=0, le=2.0, description="m/s")
    turn_radius: float = Field(0.7, gt=0, le=2.0)
    start_at: float = Field(0.25, ge=0.05, le=0.95, description="fraction of the south corridor from its west end")
    laps: int = Field(1, ge=1, le=5, description="times round the ring")
    overlap: float = Field(25.0, ge=0, le=500.0, description="metres on past the start at the end")
    robot_length: float = Field(0.5, gt=0)
    robot_width: float = Field(0.45, gt=0)
    min_clearance: float = Field(0.15, ge=0, description="robot outline to any obstacle")
    start_jitter: float = Field(
        0.05, ge=0, le=0.1,
        description="m: the whole route is shifted by a seeded offset, uniform in [0, start_jitter) in x and y, "
        "so the walls fall at a random phase of the map's grid (0: along the corridors' centre lines)",
    )


# Wheel odometry for the building: a heading that drifts by 0.12 degrees a metre (17 degrees once
# round the office floor's 144 m) puts the odometry 4-5.4 m from the truth when the robot is back at
# its start (seeds 0-7; tests/sim/test_building.py checks 3 m). The 2 % scale error is what the
# filter cannot see along a corridor whose ends are out of range (docs/RESULTS.md, "The building").
BUILDING_ODOMETRY = OdometryParams(scale_error=0.02, heading_drift_deg_per_m=0.12)


class BuildingParams(_Section):
    layout: BuildingLayoutParams = BuildingLayoutParams()
    sensor: LaserParams = LaserParams()
    odometry: OdometryParams = BUILDING_ODOMETRY
    path: BuildingPathParams = BuildingPathParams()
    start_stamp: float = Field(0.0, ge=0, description="stamp of the first scan, s")

    @classmethod
    def preset(cls, size: str = "office", plan: str | None = None) -> BuildingParams:
        """The parameters of a size of :data:`BUILDING_SIZES`, with ``plan`` (ring, eight) when given."""
        if size not in BUILDING_SIZES:
            raise ValueError(f"unknown size {size!r} (choose from {', '.join(BUILDING_SIZES)})")
        d = {k: dict(v) for k, v in BUILDING_SIZES[size].items()}
        if plan is not None:
            d.setdefault("layout", {})["plan"] = plan
        return cls.model_validate(d)


# Sections that differ from the defaults, per size.
BUILDING_SIZES: dict[str, dict] = {
    # An office floor: a 54 x 14 m block of rooms, 2 m corridors, the ring 144 m round; its 56 m
    # corridors outreach the 30 m laser.
    "office": {},
    # A longer floor, the ring 200 m round.
    "large": {"layout": {"block_length": 80.0, "block_width": 16.0, "alcoves": 3}, "path": {"overlap": 30.0}},
    # For tests: a 10 x 6 m block (the ring 40 m round), a coarse and slow laser, a fast robot.
    "tiny": {
        "layout": {
            "block_length": 10.0, "block_width": 6.0, "room_width": 5.0, "alcoves": 1,
            "side_corridor_length": 3.0, "pilaster_spacing": 4.0,
        },
        "sensor": {"rate_hz": 4.0, "angular_resolution_deg": 1.0},
        "path": {"speed": 1.0, "overlap": 6.0},
    },
}
