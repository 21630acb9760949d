"""Trajectory files in TUM form (``stamp x y z qx qy qz qw``, one pose a line), as evo reads them.

Written planar: z = 0 and the quaternion a rotation about z by the yaw. Read from any TUM file: x, y
and the yaw of the quaternion (its rotation about z, ``atan2(2(wz + xy), w² + x² - y² - z²)``).
Stamps are written with microseconds (``%.6f``): Unix stamps near 1e9 s need every digit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, OutputError
from ..rotation import quaternion_to_yaw, yaw_to_quaternion
from ..se2 import wrap_angle
from ..types import Trajectory
from .rows import numeric_rows

__all__ = ["write_tum", "read_tum"]

TUM_HEADER = "# timestamp x y z qx qy qz qw"


def write_tum(path: str | Path, traj: Trajectory) -> None:
    """Write ``traj`` as a TUM file with a ``#`` header line."""
    path = Path(path)
    q = yaw_to_quaternion(traj.poses[:, 2])
    try:
        with open(path, "w", encoding="ascii", newline="\n") as f:
            f.write(TUM_HEADER + "\n")
            for t, (x, y, _), (qx, qy, qz, qw) in zip(traj.stamps.tolist(), traj.poses.tolist(), q.tolist()):
                f.write(f"{t:.6f} {x:.9f} {y:.9f} 0 {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}\n")
    except OSError as err:
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from err


def read_tum(path: str | Path) -> Trajectory:
    """Read a TUM file (space- or comma-separated; ``#`` comments and blank lines skipped)."""
    src = str(path)
    stamps: list[float] = []
    rows: list[list[float]] = []
    for lineno, values in numeric_rows(path, 8, "stamp x y z qx qy qz qw", commas=True):
        if not any(values[4:]):
            raise InputError(src, "zero quaternion", line=lineno)
        stamps.append(values[0])
        rows.append(values[1:])
    if not stamps:
        raise InputError(src, "no poses in trajectory file")
    a = np.array(rows, dtype=np.float64)
    poses = np.column_stack((a[:, 0], a[:, 1], wrap_angle(quaternion_to_yaw(a[:, 3:7]))))
    return Trajectory(np.array(stamps, dtype=np.float64), poses)
