"""A run as a ROS 2 bag (MCAP storage) for RViz or Foxglove: the final map, the trajectory, TF over
time and, optionally, the scans.

Topics written (ROS 2 Humble message layouts, CDR), with the frame names of the input
(:class:`~coopslam.datasets.base.Frames`: base, odom and laser frames of a ROS bag; ``base_link``,
``odom`` and ``laser`` for a CARMEN log):

* ``/map`` (``nav_msgs/msg/OccupancyGrid``, frame ``map``): the final map, once, written at the run's
  first stamp so it shows during the whole replay (QoS reliable + transient-local, like ``map_server``);
  its header stamp is the last scan's, the time the map is of. Cells 100 occupied, 0 free, -1 unknown,
  by the same thresholds as map.pgm (``map.export_occupied`` / ``map.export_free``), as ``map_server``
  publishes a trinary map: Nav2's static layer reads 100 as lethal. Row-major from the origin cell
  (coopslam's row 0 is the map's bottom row, as in ``OccupancyGrid``).
* ``/trajectory`` (``nav_msgs/msg/Path``, frame ``map``): every pose of the trajectory, once, at the
  first stamp (transient-local too). One growing path per stamp would make the bag quadratic in size.
* ``/tf`` (``tf2_msgs/msg/TFMessage``) at each stamp: ``map → odom`` and ``odom → base`` (REP-105) when
  odometry poses are given; without them (laser odometry: the input has no odom frame) ``map → base``
  directly.
* ``/tf_static``: ``base → laser``, the laser mount (when the laser frame is not the base frame).
* ``/scan`` (``sensor_msgs/msg/LaserScan``, frame laser), when scans are given: each scan at its
  stamp, so a replay draws it over the map.

``path`` ending in ``.mcap`` is written as that single MCAP file (replaced if it exists; it holds its
own schemas, so ``ros2 bag play FILE.mcap`` and Foxglove read it); any other path becomes a ROS 2 bag
folder (``metadata.yaml`` plus one ``.mcap``), which must not exist yet.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..datasets.base import Frames, frames_of
from ..errors import OutputError
from ..mapping.image import FREE_THRESH, OCCUPIED_THRESH, MapImage
from ..rotation import yaw_to_quaternion
from ..se2 import compose, inverse
from ..types import Scan

if TYPE_CHECKING:
    from ..mapper import MappingResult

__all__ = ["write_bag_out", "write_run_bag", "occupancy_grid_data"]


def occupancy_grid_data(m: MapImage, occupied_thresh: float = OCCUPIED_THRESH,
                        free_thresh: float = FREE_THRESH) -> np.ndarray:
    """int8 (H*W,) ``OccupancyGrid.data``, row-major from row 0: 100 where the occupancy probability is
    above ``occupied_thresh``, 0 below ``free_thresh``, -1 otherwise (as map.pgm: :meth:`MapImage.trinary`)."""
    t = m.trinary(occupied_thresh, free_thresh)
    return np.choose(t + 1, np.array([-1, 0, 100], dtype=np.int8)).astype(np.int8).reshape(-1)


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def _check_poses(name: str, stamps, poses) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(stamps, dtype=np.float64).reshape(-1)
    p = np.asarray(poses, dtype=np.float64)
    if p.shape != (s.size, 3):
        raise ValueError(f"{name}: poses must have shape ({s.size}, 3), got {p.shape}")
    if not (np.isfinite(s).all() and np.isfinite(p).all()):
        raise ValueError(f"{name}: stamps and poses must be finite")
    if s.size > 1 and np.any(np.diff(s) < 0):
        raise ValueError(f"{name}: stamps must not decrease")
    return s, p


class _Builder:
    """ROS 2 messages from the Humble typestore."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.ts = get_typestore(Stores.ROS2_HUMBLE)
        self.t = self.ts.types

    def time(self, ns: int):
        return self.t["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, ns: int, frame: str):
        return self.t["std_msgs/msg/Header"](stamp=self.time(ns), frame_id=frame)

    def quaternion(self, yaw: float):
        qx, qy, qz, qw = yaw_to_quaternion(yaw).tolist()
        return self.t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)

    def pose(self, x: float, y: float, yaw: float):
        t = self.t
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=self.quaternion(yaw),
        )

    def transform(self, ns: int, parent: str, child: str, x: float, y: float, yaw: float):
        t = self.t
        tr = t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
            rotation=self.quaternion(yaw),
        )
        return t["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent), child_frame_id=child, transform=tr
        )

    def grid(self, ns: int, frame: str, m: MapImage, occupied_thresh: float, free_thresh: float):
        h, w = m.shape
        info = self.t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(ns),
            resolution=float(m.resolution),
            width=int(w),
            height=int(h),
            origin=self.pose(*m.origin),
        )
        return self.t["nav_msgs/msg/OccupancyGrid"](
            header=self.header(ns, frame), info=info, data=occupancy_grid_data(m, occupied_thresh, free_thresh)
        )

    def scan(self, ns: int, frame: str, s: Scan):
        n = s.n_beams
        return self.t["sensor_msgs/msg/LaserScan"](
            header=self.header(ns, frame),
            angle_min=float(s.angle_min),
            angle_max=float(s.angle_min + (n - 1) * s.angle_increment),
            angle_increment=float(s.angle_increment),
            time_increment=0.0,
            scan_time=0.0,
            range_min=float(s.range_min),
            range_max=float(s.range_max),
            ranges=np.asarray(s.ranges, dtype=np.float32),
            intensities=np.zeros(0, dtype=np.float32),
        )

    def path(self, ns: int, frame: str, stamps: np.ndarray, poses: np.ndarray):
        ps = self.t["geometry_msgs/msg/PoseStamped"]
        items = [ps(header=self.header(_ns(s), frame), pose=self.pose(*p)) for s, p in zip(stamps, poses)]
        return self.t["nav_msgs/msg/Path"](header=self.header(ns, frame), poses=items)


def _latched():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return [
        Qos(
            QosHistory.KEEP_LAST,
            1,
            QosReliability.RELIABLE,
            QosDurability.TRANSIENT_LOCAL,
            zero,
            zero,
            QosLiveliness.AUTOMATIC,
            zero,
            False,
        )
    ]


def write_bag_out(
    path: str | Path,
    occupancy: MapImage,
    stamps,
    poses,
    map_to_odom=None,
    *,
    map_to_odom_stamps=None,
    odom_poses=None,
    frames: Frames | None = None,
    laser_mount=None,
    scans: Iterable[Scan] | None = None,
    occupied_thresh: float = OCCUPIED_THRESH,
    free_thresh: float = FREE_THRESH,
    map_frame: str = "map",
) -> Path:
    """Write the run as a ROS 2 MCAP bag; returns the path written.

    stamps: (n,) seconds; poses: (n, 3) the trajectory (base poses in the map frame).
    map_to_odom: (m, 3) poses of the odom frame in the map frame at ``map_to_odom_stamps`` (m,), or at
      ``stamps`` when those are None; None: computed as ``pose ⊕ odom⁻¹`` from ``odom_poses``.
    odom_poses: (n, 3) odometry poses of the base at ``stamps``, published as ``odom → base``; None (and
      no ``map_to_odom``): ``map → base`` is published instead.
    frames: the frame names (default :class:`~coopslam.datasets.base.Frames`). laser_mount: (x, y, yaw)
      of the laser in the base frame, for ``/tf_static`` (None: none written).
    scans: read in stamp order and written to ``/scan`` (streamed: memory does not grow with them).
    occupied_thresh, free_thresh: the map's trinary thresholds (those of map.pgm).
    """
    path = Path(path)
    frames = frames or Frames()
    stamps, poses = _check_poses("trajectory", stamps, poses)
    if stamps.size == 0:
        raise ValueError("trajectory is empty")
    if odom_poses is not None:
        _, odom_poses = _check_poses("odometry", stamps, odom_poses)
    b = _Builder()
    tf_items: list[tuple[int, int, object]] = []  # (ns, order, message)
    if map_to_odom is None and odom_poses is None:
        for s, p in zip(stamps, poses):
            tf_items.append((_ns(s), 0, b.transform(_ns(s), map_frame, frames.base, *p)))
        m2o_s = stamps
    else:
        if map_to_odom is None:
            m2o_s, m2o = stamps, compose(poses, inverse(odom_poses))
        else:
            m2o_s, m2o = _check_poses(
                "map_to_odom", stamps if map_to_odom_stamps is None else map_to_odom_stamps, map_to_odom
            )
        for s, p in zip(m2o_s, m2o):
            tf_items.append((_ns(s), 0, b.transform(_ns(s), map_frame, frames.odom, *p)))
        if odom_poses is not None:
            for s, p in zip(stamps, odom_poses):
                tf_items.append((_ns(s), 1, b.transform(_ns(s), frames.odom, frames.base, *p)))
    tf_items.sort(key=lambda x: (x[0], x[1]))
    first = _ns(min(stamps[0], m2o_s[0]) if m2o_s.size else stamps[0])
    last = _ns(stamps[-1])
    static = []
    if laser_mount is not None and frames.laser != frames.base:
        static.append(b.transform(first, frames.base, frames.laser, *np.asarray(laser_mount, dtype=np.float64)))
    content = _Content(occupancy, occupied_thresh, free_thresh, stamps, poses, tf_items, static, scans, frames,
                       first, last, map_frame)

    single = path.suffix.lower() == ".mcap"
    if single:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
        except OSError as err:
            raise OutputError(f"{path.parent}: cannot write bag: {err.strerror or err}") from err
        folder = tmp / "bag"
    else:
        if path.exists():
            raise OutputError(f"{path}: exists already; remove it or choose another --bag-out")
        folder = path
    try:
        _write(folder, b, content)
        if single:
            (mcap,) = folder.glob("*.mcap")
            mcap.replace(path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write bag: {err.strerror or err}") from err
    finally:
        if single:
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def write_run_bag(path: str | Path, result: MappingResult, dataset=None, *, scans: bool = False) -> Path:
    """The bag of a finished run (``coopslam map --bag-out``): its map at the thresholds of its map.pgm,
    its trajectory, TF in the frames of ``dataset`` (:func:`~coopslam.datasets.base.frames_of`), the
    laser mount of its first scan on ``/tf_static``, and with ``scans`` every scan on ``/scan`` (the
    dataset read once more; without a dataset there are neither)."""
    mc = result.config.map
    mount, stream = None, None
    if dataset is not None:
        with _quiet_reader():
            first = _first_scan(dataset)
        mount = None if first is None else first.laser_offset
        if scans:
            stream = _reread(dataset)
    return write_bag_out(
        path, result.map, result.trajectory.stamps, result.trajectory.poses, odom_poses=result.odometry,
        frames=frames_of(dataset), laser_mount=mount, scans=stream,
        occupied_thresh=mc.export_occupied, free_thresh=mc.export_free,
    )


@contextmanager
def _quiet_reader() -> Iterator[None]:
    """Reading the input again: its warnings were given by the run already."""
    logger = logging.getLogger("coopslam.datasets")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _first_scan(dataset) -> Scan | None:
    it = iter(dataset)
    try:
        return next(it, None)
    finally:
        close = getattr(it, "close", None)
        if close is not None:
            close()


def _reread(dataset) -> Iterator[Scan]:
    with _quiet_reader():
        yield from dataset


@dataclass
class _Content:
    """What :func:`_write` puts in the bag."""

    occupancy: MapImage
    occupied_thresh: float
    free_thresh: float
    stamps: np.ndarray
    poses: np.ndarray
    tf_items: list  # (ns, order, TransformStamped), in time order
    static: list  # TransformStamped for /tf_static
    scans: Iterable[Scan] | None
    frames: Frames
    first: int  # ns
    last: int  # ns
    map_frame: str


def _write(folder: Path, b: _Builder, c: _Content) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.errors import WriterError

    tf_type = "tf2_msgs/msg/TFMessage"
    tfm = b.t[tf_type]
    try:
        with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            c_map = w.add_connection(
                "/map", "nav_msgs/msg/OccupancyGrid", typestore=b.ts, offered_qos_profiles=_latched()
            )
            c_path = w.add_connection(
                "/trajectory", "nav_msgs/msg/Path", typestore=b.ts, offered_qos_profiles=_latched()
            )
            c_tf = w.add_connection("/tf", tf_type, typestore=b.ts)
            grid = b.grid(c.last, c.map_frame, c.occupancy, c.occupied_thresh, c.free_thresh)
            w.write(c_map, c.first, b.ts.serialize_cdr(grid, "nav_msgs/msg/OccupancyGrid"))
            path = b.path(c.last, c.map_frame, c.stamps, c.poses)
            w.write(c_path, c.first, b.ts.serialize_cdr(path, "nav_msgs/msg/Path"))
            if c.static:
                c_static = w.add_connection("/tf_static", tf_type, typestore=b.ts, offered_qos_profiles=_latched())
                w.write(c_static, c.first, b.ts.serialize_cdr(tfm(transforms=c.static), tf_type))
            pending = iter(c.tf_items)
            item = next(pending, None)
            if c.scans is not None:
                c_scan = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=b.ts)
                for scan in c.scans:  # in stamp order, with the transforms up to each scan first
                    ns = _ns(scan.stamp)
                    while item is not None and item[0] <= ns:
                        w.write(c_tf, item[0], b.ts.serialize_cdr(tfm(transforms=[item[2]]), tf_type))
                        item = next(pending, None)
                    msg = b.scan(ns, c.frames.laser, scan)
                    w.write(c_scan, ns, b.ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
            while item is not None:
                w.write(c_tf, item[0], b.ts.serialize_cdr(tfm(transforms=[item[2]]), tf_type))
                item = next(pending, None)
    except WriterError as err:
        raise OutputError(f"{folder}: cannot write bag: {err}") from err
