"""The contract every data source follows, and the dispatch from a path to its reader.

A dataset is an iterable of :class:`~coopslam.types.Scan` in stamp order, read lazily (streamed), with a
``stats`` attribute (:class:`~coopslam.types.ReadStats`) filled while iterating and a ``name``.
Readers raise :class:`~coopslam.errors.InputError` naming the file and line (or message) on bad input.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from ..errors import InputError
from ..types import ReadStats, Scan

__all__ = ["Dataset", "DatasetOptions", "open_dataset"]


@dataclass(frozen=True)
class DatasetOptions:
    """Options a reader may use; each reader ignores those that do not apply to its format.

    flaser_fov_steps: how a CARMEN FLASER line's 180 degrees spread over its n beams: "n-1"
      (first and last beam at -90/+90 degrees, increment pi/(n-1)) or "n" (increment pi/n, centred).
    max_range: metres; readings at or beyond it are no-hits. None: from the log (PARAM, message) or 80 m.
    scan_topic, odom_topic, base_frame: ROS bag selections (None: found automatically).
    """

    flaser_fov_steps: str = "n-1"
    max_range: float | None = None
    scan_topic: str | None = None
    odom_topic: str | None = None
    base_frame: str | None = None
    min_height: float | None = None
    max_height: float | None = None
    cloud_angular_resolution: float | None = None
    deskew: bool = False


@runtime_checkable
class Dataset(Protocol):
    name: str
    stats: ReadStats

    def __iter__(self) -> Iterator[Scan]: ...


CARMEN_SUFFIXES = (".clf", ".log", ".clf.gz", ".log.gz", ".carmen", ".carmen.gz")


def open_dataset(path: str | Path, options: DatasetOptions | None = None) -> Dataset:
    """Pick the reader from the path: CARMEN logs by suffix, ROS bags (``.bag`` file, ``.mcap``,
    or a ROS 2 bag folder) through ``rosbags``."""
    path = Path(path)
    options = options or DatasetOptions()
    if not path.exists():
        raise InputError(str(path), "no such file or directory")
    name = path.name.lower()
    if path.is_file() and name.endswith(CARMEN_SUFFIXES):
        from .carmen import CarmenLog

        return CarmenLog(path, options)
    if name.endswith((".bag", ".mcap", ".db3")) or path.is_dir():
        from .rosbag import RosbagDataset

        return RosbagDataset(path, options)
    raise InputError(str(path), f"unknown log format (expected a CARMEN log {', '.join(CARMEN_SUFFIXES)} or a ROS bag)")
