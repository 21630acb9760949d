"""Parameters of the hen-house simulation: one immutable, validated section per part, gathered in
:class:`SimulationParams`. Unknown keys are rejected. Lengths in metres, angles in degrees where the
name says ``_deg``, rates in Hz. ``SimulationParams.preset("paper" | "small" | "tiny")`` gives the
sizes of :data:`SIZES`."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "LayoutParams",
    "SensorParams",
    "OdometryParams",
    "PathParams",
    "SimulationParams",
    "SIZES",
    "NO_RETURN_FREE",
    "MAP_RESOLUTION",
    "MAP_FREE_LOGODDS",
]

# Mapping a simulated log: a beam of the Mid-360 with no return clears free space this far (m) (the
# `--no-return-free` option). Down an aisle the beams along it leave 40 m without a return; GMapping
# ignores such beams, so the laser's own row along each aisle would stay unknown.
NO_RETURN_FREE = 10.0

# ... and the written map's cell size (m; the `--export-resolution` option) for measuring it: a trinary
# map puts each face only within its cell, and an aisle width has two faces (bench/gtposes.py). The
# filter keeps its 0.05 m cells. At 0.02 m, finer than the 2 cm range noise, a row-end panel came out
# holed and one measuring line of 36 ran on to a divider 67 m away (docs/RESULTS.md).
MAP_RESOLUTION = 0.025

# ... and its log-odds for a traversed cell (the `--export-l-free` option): with the filter's -0.4 the
# cell in front of each face comes out occupied and every face is drawn a few mm towards the laser
# (from ground-truth poses the house read 1.0 cm short, the rows 1.1 cm long; docs/RESULTS.md)
MAP_FREE_LOGODDS = -0.6


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class LayoutParams(_Section):
    """A layered-cage house, long axis along x; house frame origin at the inner corner of the near end
    wall and the first side wall. Cage rows are centred between the end walls unless
    ``near_cross_aisle`` says how long the cross aisle at x = 0 is."""

    house_length: float = Field(98.0, gt=0, le=500.0, description="between the inner faces of the end walls")
    row_length: float = Field(91.3, gt=0, le=500.0, description="cage row, end face to end face")
    rows: int = Field(3, ge=1, le=20)
    row_depth: float = Field(1.3, gt=0, le=10.0, description="across a row, cage face to cage face")
    aisle_width: float = Field(0.82, gt=0, le=10.0, description="cage face to cage face across an aisle between rows")
    side_aisle_width: float = Field(0.95, ge=0, le=10.0, description="outer cage face to side wall (0: no side aisle)")
    near_cross_aisle: float | None = Field(None, gt=0, description="cross aisle at x = 0 (None: centred rows)")
    mesh_pass: float = Field(0.3, ge=0, lt=1, description="chance a beam passes a cage face at normal incidence")
    divider_spacing: float = Field(1.2, ge=0.1, description="cage dividers along a row")
    divider_pass: float = Field(0.3, ge=0, lt=1)
    post_spacing: float = Field(2.4, ge=0.1, description="frame posts along each cage face")
    post_radius: float = Field(0.025, gt=0)
    pillars: bool = Field(True, description="a pillar against the middle of each row end")
    pillar_radius: float = Field(0.15, gt=0)
    feed_trough_depth: float = Field(0.0, ge=0, description="troughs this far in front of the faces (0: none)")
    fan_openings: int = Field(2, ge=0, le=20, description="fan openings in each side wall near the far end")
    fan_width: float = Field(1.2, gt=0)
    fan_pass: float = Field(0.8, ge=0, lt=1, description="chance a beam passes a fan guard")
    caged_hens: float = Field(0.5, ge=0, le=1, description="chance a cage holds a hen the scan plane cuts")
    people: int = Field(1, ge=0, le=20, description="people walking the cross aisles")
    birds: int = Field(2, ge=0, le=100, description="loose birds wandering in the cross aisles")

    @property
    def house_width(self) -> float:
        inner = max(self.rows - 1, 0) * self.aisle_width
        return self.rows * self.row_depth + inner + 2.0 * self.side_aisle_width

    @property
    def cross_aisles(self) -> tuple[float, float]:
        """Lengths (x extent) of the near and the far cross aisle."""
        spare = self.house_length - self.row_length
        near = spare / 2.0 if self.near_cross_aisle is None else self.near_cross_aisle
        return near, spare - near

    @model_validator(mode="after")
    def _fits(self) -> LayoutParams:
        near, far = self.cross_aisles
        if near <= 0 or far <= 0:
            raise ValueError(
                f"rows of {self.row_length} m leave no cross aisles in a house of {self.house_length} m "
                f"(near {near:.3f} m, far {far:.3f} m)"
            )
        if 2.0 * self.feed_trough_depth >= self.aisle_width:
            raise ValueError("feed troughs fill the aisle")
        return self


class SensorParams(_Section):
    """A Livox Mid-360 seen as a 2D scan: 360°, a range window, Gaussian range noise, random dropouts.

    No-returns are written as follows: nothing within range_max → range_max; a dropout or a hit closer
    than range_min → 0 (both are no-hits for the CARMEN reader)."""

    rate_hz: float = Field(10.0, gt=0, le=100)
    # at least 0.1 degrees (3600 beams a turn): finer than any 2D lidar, and a log grows with it (the paper
    # house at 0.0001 degrees would be hundreds of GB)
    angular_resolution_deg: float = Field(0.5, ge=0.1, le=10)
    range_min: float = Field(0.1, ge=0)
    range_max: float = Field(40.0, gt=0, le=200.0)
    range_noise: float = Field(0.02, ge=0, description="standard deviation, m")
    dropout: float = Field(0.01, ge=0, lt=1, description="chance a beam returns nothing")
    offset: tuple[float, float, float] = Field((0.15, 0.0, 0.0), description="laser pose on the robot (x, y, yaw rad)")

    @model_validator(mode="after")
    def _whole_turn(self) -> SensorParams:
        n = 360.0 / self.angular_resolution_deg
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"angular_resolution_deg must divide 360, got {self.angular_resolution_deg}")
        if self.range_min >= self.range_max:
            raise ValueError("range_min must be below range_max")
        return self

    @property
    def n_beams(self) -> int:
        return int(round(360.0 / self.angular_resolution_deg))


class OdometryParams(_Section):
    """Wheel odometry errors, applied to each true motion increment (robot frame).

    Systematic: travelled distance × (1 + scale_error); heading drifts heading_drift_deg_per_m per metre.
    Random, independent per step and growing with the square root of the distance (a random walk):
    translation σ = trans_noise · √d, heading σ = heading_noise_deg · √d + turn_noise · |Δθ|."""

    scale_error: float = Field(0.005, gt=-0.5, lt=0.5)
    heading_drift_deg_per_m: float = 0.02
    trans_noise: float = Field(0.005, ge=0, description="m per √m")
    heading_noise_deg: float = Field(0.05, ge=0, description="degrees per √m")
    turn_noise: float = Field(0.01, ge=0, description="fraction of the turned angle (σ)")


class PathParams(_Section):
    """The reciprocating loop: down one aisle, along the cross aisle, back up the next... and back to
    the start, then ``overlap`` metres into the first aisle again (loop closure)."""

    speed: float = Field(0.4, gt=0, le=2.0, description="m/s")
    turn_radius: float = Field(0.8, gt=0)
    overlap: float = Field(3.0, ge=0, le=500.0)
    robot_length: float = Field(0.49, gt=0)
    robot_width: float = Field(0.50, gt=0)
    min_clearance: float = Field(0.10, ge=0, description="robot outline to any obstacle")
    start_jitter: float = Field(
        0.05, ge=0, le=0.1,
        description="m: the whole path is shifted by a seeded offset, uniform in [0, start_jitter) in x and y, "
        "so the walls fall at a random phase of the map's grid, as for a robot put down by hand (0: the path "
        "runs through the aisle centres and every wall is at a fixed phase)",
    )


class SimulationParams(_Section):
    layout: LayoutParams = LayoutParams()
    sensor: SensorParams = SensorParams()
    odometry: OdometryParams = OdometryParams()
    path: PathParams = PathParams()
    start_stamp: float = Field(0.0, ge=0, description="stamp of the first scan, s")

    @classmethod
    def preset(cls, size: Literal["paper", "small", "tiny"] = "paper") -> SimulationParams:
        if size not in SIZES:
            raise ValueError(f"unknown size {size!r} (choose from {', '.join(SIZES)})")
        return cls.model_validate(SIZES[size])


# Sections that differ from the defaults, per size. With path.start_jitter 0 every wall and face of
# the defaults lies at an odd multiple of 2.5 cm in the start frame: in mid-cell of a 5 cm map, on a cell
# boundary of a 2.5 cm map (the worst case for measuring); the default jitter draws the phase per seed.
SIZES: dict[str, dict] = {
    # The house of the paper: 98.00 m long, cage rows of 91.30 m, 0.82 m between cage rows.
    "paper": {},
    # A quick one for trying things: 20 m long, two rows.
    "small": {"layout": {"house_length": 20.0, "row_length": 16.3, "rows": 2, "fan_openings": 1}},
    # For tests: 10 m long, two rows, a coarse and slow sensor.
    "tiny": {
        "layout": {"house_length": 10.0, "row_length": 6.3, "rows": 2, "fan_openings": 1, "divider_spacing": 1.05},
        "sensor": {"rate_hz": 2.0, "angular_resolution_deg": 1.0},
        # no placement jitter: every face in mid-cell of a 5 cm map, where a map from ground-truth poses
        # measures to within noise (the tests check that)
        "path": {"speed": 0.5, "start_jitter": 0.0},
    },
}
