"""The contract every data source follows, and the dispatch from a path to its reader.

A dataset is an iterable of :class:`~coopslam.types.Scan` in stamp order, read lazily (streamed), with a
``stats`` attribute (:class:`~coopslam.types.ReadStats`) filled while iterating, a ``name``, and
``expected_scans``: how many scans it holds when the reader can tell without reading them (a bag's
message count, a CARMEN log's laser lines), for a progress total; None when it cannot.
A dataset may also name its frames (``frames``, a :class:`Frames`; :func:`frames_of` gives the
defaults for one that does not), for the outputs ROS tools read.
Readers raise :class:`~coopslam.errors.InputError` naming the file and line (or message) on bad input.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from ..errors import InputError
from ..types import ReadStats, Scan
from .options import DatasetOptions

__all__ = ["Dataset", "Frames", "frames_of", "open_dataset"]


@dataclass(frozen=True)
class Frames:
    """The input's frame names (REP-105): ``base`` the robot, ``odom`` its odometry's fixed frame,
    ``laser`` the frame of the scans as read (the base frame for a cloud projected to a scan in it)."""

    base: str = "base_link"
    odom: str = "odom"
    laser: str = "laser"


def frames_of(dataset: object) -> Frames:
    """``dataset.frames``, or the defaults (``base_link``, ``odom``, ``laser``) for one without."""
    frames = getattr(dataset, "frames", None)
    return frames if isinstance(frames, Frames) else Frames()


@runtime_checkable
class Dataset(Protocol):
    name: str
    stats: ReadStats
    expected_scans: int | None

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
