"""Plain data passed between the parts of coopslam.

Poses are ``numpy`` arrays ``(x, y, theta)`` of dtype float64 (see :mod:`coopslam.se2`); stamps are
seconds as float64. Everything here is immutable once built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Scan", "ReadStats", "Trajectory"]


@dataclass(frozen=True, eq=False)
class Scan:
    """One planar range scan with its own geometry.

    ranges: float64 (n,), metres; NaN, inf, <= range_min and >= range_max are no-hits.
    Beam ``i`` points at ``angle_min + i * angle_increment`` radians in the laser frame.
    odom: the robot's odometry pose (x, y, theta) at the scan's stamp, or None when the source has none.
    laser_offset: the laser's pose in the robot base frame (x, y, theta).
    source: where the scan came from (``file:line`` or ``bag:topic#k``), for messages.
    """

    stamp: float
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    odom: np.ndarray | None
    laser_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""

    @property
    def n_beams(self) -> int:
        return int(self.ranges.shape[0])

    def angles(self) -> np.ndarray:
        """Beam angles in the laser frame, float64 (n,)."""
        return self.angle_min + self.angle_increment * np.arange(self.n_beams, dtype=np.float64)

    def valid_mask(self, usable_range: float | None = None) -> np.ndarray:
        """Beams that are real hits: finite, > range_min, < range_max (and <= usable_range if given)."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(r) & (r > max(self.range_min, 0.0)) & (r < self.range_max)
            if usable_range is not None:
                ok &= r <= usable_range
        return ok

    def points(self, usable_range: float | None = None) -> np.ndarray:
        """Valid beam endpoints in the robot base frame, float64 (m, 2)."""
        ok = self.valid_mask(usable_range)
        a = self.angles()[ok]
        r = self.ranges[ok]
        x = r * np.cos(a)
        y = r * np.sin(a)
        ox, oy, ot = self.laser_offset
        c, s = np.cos(ot), np.sin(ot)
        return np.column_stack((ox + c * x - s * y, oy + s * x + c * y))


@dataclass
class ReadStats:
    """Oddities a reader met and handled, for the run report."""

    lines: int = 0
    scans: int = 0
    odometry_messages: int = 0
    skipped_backwards_stamps: int = 0
    skipped_duplicate_stamps: int = 0
    invalid_beams: int = 0
    max_range_beams: int = 0
    comments: int = 0
    unknown_records: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "lines": self.lines,
            "scans": self.scans,
            "odometry_messages": self.odometry_messages,
            "skipped_backwards_stamps": self.skipped_backwards_stamps,
            "skipped_duplicate_stamps": self.skipped_duplicate_stamps,
            "invalid_beams": self.invalid_beams,
            "max_range_beams": self.max_range_beams,
            "comments": self.comments,
            "unknown_records": dict(self.unknown_records),
            "notes": list(self.notes),
        }


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Timed planar poses.

    stamps: float64 (n,), seconds. poses: float64 (n, 3), (x, y, theta) in metres and radians.
    Stamps are expected in increasing order (metrics sort them when they are not).
    """

    stamps: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        stamps = np.asarray(self.stamps, dtype=np.float64).reshape(-1)
        poses = np.asarray(self.poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must have shape (n, 3), got {poses.shape}")
        if poses.shape[0] != stamps.shape[0]:
            raise ValueError(f"{stamps.shape[0]} stamps but {poses.shape[0]} poses")
        object.__setattr__(self, "stamps", stamps)
        object.__setattr__(self, "poses", poses)

    def __len__(self) -> int:
        return int(self.stamps.shape[0])
