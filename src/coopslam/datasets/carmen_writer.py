"""Writing CARMEN log lines: the counterpart of :mod:`coopslam.datasets.carmen`.

Each ``format_*`` function returns one line (no trailing newline) that :class:`~coopslam.datasets.carmen.CarmenLog`
reads back. :class:`CarmenWriter` writes them to a plain or gzipped file (chosen by the ``.gz`` suffix).

Number formats: ranges ``%.3f`` (millimetres; ``nan``/``inf`` written as such), poses ``%.6f``, angles and
stamps ``%.6f`` (Unix stamps near 1e9 s keep microseconds).
"""

from __future__ import annotations

import gzip
import io
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np

from ..errors import OutputError
from ..se2 import compose
from ..types import Scan

__all__ = [
    "format_flaser",
    "format_robotlaser1",
    "format_odom",
    "format_param",
    "format_comment",
    "CarmenWriter",
    "DEFAULT_HOSTNAME",
]

DEFAULT_HOSTNAME = "coopslam"


def _host(hostname: str) -> str:
    if not hostname or any(c.isspace() for c in hostname):
        raise ValueError(f"hostname must be one non-empty word, got {hostname!r}")
    return hostname


def _pose(p, what: str) -> np.ndarray:
    a = np.asarray(p, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"{what} must be a pose (x, y, theta), got shape {a.shape}")
    return a


def _ranges(r) -> np.ndarray:
    a = np.asarray(r, dtype=np.float64)
    if a.ndim != 1 or a.shape[0] == 0:
        raise ValueError(f"ranges must be a non-empty 1-D array, got shape {a.shape}")
    return a


def _join(values: np.ndarray, fmt: str) -> str:
    return " ".join(fmt % v for v in values.tolist())


def _tail(stamp: float, hostname: str, logger_stamp: float | None) -> str:
    logger = stamp if logger_stamp is None else logger_stamp
    return f"{stamp:.6f} {_host(hostname)} {logger:.6f}"


def format_flaser(
    ranges: Sequence[float] | np.ndarray,
    laser_pose: Sequence[float] | np.ndarray,
    odom_pose: Sequence[float] | np.ndarray,
    stamp: float,
    *,
    rear: bool = False,
    hostname: str = DEFAULT_HOSTNAME,
    logger_stamp: float | None = None,
) -> str:
    """An old-format laser line: ``FLASER n r1..rn x y theta odom_x odom_y odom_theta stamp host logger_stamp``.

    ranges: float (n,) metres. laser_pose: the laser's pose (x, y, theta) in the odometry frame (the
    robot's odometry pose composed with the laser offset). odom_pose: the robot's odometry pose.
    rear: write ``RLASER`` (the rear laser) instead of ``FLASER``.
    """
    r = _ranges(ranges)
    lp = _pose(laser_pose, "laser_pose")
    op = _pose(odom_pose, "odom_pose")
    tag = "RLASER" if rear else "FLASER"
    return (
        f"{tag} {r.shape[0]} {_join(r, '%.3f')} {_join(lp, '%.6f')} {_join(op, '%.6f')} "
        f"{_tail(stamp, hostname, logger_stamp)}"
    )


def format_robotlaser1(
    ranges: Sequence[float] | np.ndarray,
    laser_pose: Sequence[float] | np.ndarray,
    robot_pose: Sequence[float] | np.ndarray,
    stamp: float,
    *,
    start_angle: float,
    angular_resolution: float,
    maximum_range: float,
    field_of_view: float | None = None,
    laser_type: int = 0,
    accuracy: float = 0.01,
    remission_mode: int = 0,
    remissions: Sequence[float] | np.ndarray = (),
    tv: float = 0.0,
    rv: float = 0.0,
    forward_safety_dist: float = 0.0,
    side_safety_dist: float = 0.0,
    turn_axis: float = 0.0,
    hostname: str = DEFAULT_HOSTNAME,
    logger_stamp: float | None = None,
) -> str:
    """A ``ROBOTLASER1`` line, which carries its own beam geometry.

    ranges: float (n,) metres; beam i at ``start_angle + i * angular_resolution`` (radians, laser frame).
    field_of_view: radians; defaults to ``(n - 1) * angular_resolution``. remissions: float (m,), m may be 0.
    laser_pose, robot_pose: poses (x, y, theta) in the odometry frame (laser = robot ⊕ laser offset).
    """
    r = _ranges(ranges)
    rem = np.asarray(remissions, dtype=np.float64).reshape(-1)
    lp = _pose(laser_pose, "laser_pose")
    rp = _pose(robot_pose, "robot_pose")
    n = r.shape[0]
    fov = (n - 1) * angular_resolution if field_of_view is None else field_of_view
    rem_part = f"{rem.shape[0]}" + (f" {_join(rem, '%.6g')}" if rem.shape[0] else "")
    return (
        f"ROBOTLASER1 {int(laser_type)} {start_angle:.9f} {fov:.9f} {angular_resolution:.9f} "
        f"{maximum_range:.6f} {accuracy:.6f} {int(remission_mode)} {n} {_join(r, '%.3f')} {rem_part} "
        f"{_join(lp, '%.6f')} {_join(rp, '%.6f')} {tv:.6f} {rv:.6f} {forward_safety_dist:.6f} "
        f"{side_safety_dist:.6f} {turn_axis:.6f} {_tail(stamp, hostname, logger_stamp)}"
    )


def format_odom(
    pose: Sequence[float] | np.ndarray,
    stamp: float,
    *,
    tv: float = 0.0,
    rv: float = 0.0,
    accel: float = 0.0,
    hostname: str = DEFAULT_HOSTNAME,
    logger_stamp: float | None = None,
) -> str:
    """An ``ODOM x y theta tv rv accel stamp host logger_stamp`` line (pose in the odometry frame)."""
    p = _pose(pose, "pose")
    return f"ODOM {_join(p, '%.6f')} {tv:.6f} {rv:.6f} {accel:.6f} {_tail(stamp, hostname, logger_stamp)}"


def format_param(name: str, value: float | int | str, stamp: float = 0.0, *, hostname: str = DEFAULT_HOSTNAME) -> str:
    """A ``PARAM name value hostname stamp`` line (e.g. ``robot_frontlaser_offset``, ``robot_front_laser_max``)."""
    text = f"{value:.9g}" if isinstance(value, float) else str(value)
    for what, word in (("name", name), ("value", text)):
        if not word or any(c.isspace() for c in word):
            raise ValueError(f"PARAM {what} must be one non-empty word, got {word!r}")
    return f"PARAM {name} {text} {_host(hostname)} {stamp:.6f}"


def format_comment(text: str) -> str:
    """``# text`` lines, one per line of ``text``."""
    return "\n".join(f"# {line}".rstrip() for line in text.splitlines() or [""])


class CarmenWriter:
    """Writes CARMEN lines to ``path`` (gzip when the name ends in ``.gz``). A context manager.

    >>> with CarmenWriter("sim.clf.gz") as w:                       # doctest: +SKIP
    ...     w.comment("simulated")
    ...     w.write(format_odom((0, 0, 0), 1.0))
    ...     w.write_scan(scan)
    """

    def __init__(self, path: str | Path, *, hostname: str = DEFAULT_HOSTNAME) -> None:
        self.path = Path(path)
        self.hostname = _host(hostname)
        self.lines = 0
        self._file: io.TextIOBase | None = None

    def __enter__(self) -> CarmenWriter:
        try:
            if self.path.name.endswith(".gz"):
                self._file = gzip.open(self.path, "wt", encoding="ascii", newline="\n")  # type: ignore[assignment]
            else:
                self._file = open(self.path, "w", encoding="ascii", newline="\n")  # noqa: SIM115
        except OSError as err:
            raise OutputError(f"{self.path}: cannot write: {err.strerror or err}") from err
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def write(self, line: str) -> None:
        """Write one line (or several joined by newlines); the newline is added."""
        if self._file is None:
            raise ValueError("CarmenWriter is not open (use it in a with block)")
        try:
            self._file.write(line.rstrip("\n") + "\n")
        except OSError as err:
            raise OutputError(f"{self.path}: cannot write: {err.strerror or err}") from err
        self.lines += line.count("\n") + 1

    def comment(self, text: str) -> None:
        self.write(format_comment(text))

    def param(self, name: str, value: float | int | str, stamp: float = 0.0) -> None:
        self.write(format_param(name, value, stamp, hostname=self.hostname))

    def odom(self, pose: Sequence[float] | np.ndarray, stamp: float, **kw: float) -> None:
        """Write an ODOM line; ``kw``: tv, rv, accel, logger_stamp."""
        self.write(format_odom(pose, stamp, hostname=self.hostname, **kw))

    def write_scan(self, scan: Scan, robot_pose: Sequence[float] | np.ndarray | None = None) -> None:
        """Write ``scan`` as a ROBOTLASER1 line with its own geometry.

        robot_pose: the robot's odometry pose for the line; defaults to ``scan.odom`` (required then).
        The laser pose written is ``robot_pose ⊕ scan.laser_offset``.
        """
        pose = scan.odom if robot_pose is None else robot_pose
        if pose is None:
            raise ValueError("write_scan needs a robot pose: the scan has no odometry and none was given")
        rp = _pose(pose, "robot_pose")
        self.write(
            format_robotlaser1(
                scan.ranges,
                compose(rp, scan.laser_offset),
                rp,
                scan.stamp,
                start_angle=scan.angle_min,
                angular_resolution=scan.angle_increment,
                maximum_range=scan.range_max,
                hostname=self.hostname,
            )
        )
