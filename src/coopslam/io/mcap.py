"""A run as a ROS 2 bag (MCAP storage) for RViz or Foxglove: the final map, the trajectory and TF over time.

Topics written (ROS 2 Humble message layouts, CDR):

* ``/map`` (``nav_msgs/msg/OccupancyGrid``, frame ``map``): the final map, once, at the run's first
  stamp so it shows during the whole replay (QoS reliable + transient-local, like ``map_server``).
  Cells: ``round(100 p)`` for an occupancy probability ``p``, ``-1`` unknown; row-major from the origin
  cell (coopslam's row 0 is the map's bottom row, as in ``OccupancyGrid``).
* ``/trajectory`` (``nav_msgs/msg/Path``, frame ``map``): every pose of the trajectory, once, at the
  first stamp (transient-local too). One growing path per stamp would make the bag quadratic in size.
* ``/tf`` (``tf2_msgs/msg/TFMessage``): ``map → odom`` at each stamp (REP-105), and ``odom → base``
  when odometry poses are given, so the robot moves in the replay.

``path`` ending in ``.mcap`` is written as that single MCAP file (replaced if it exists; it holds its
own schemas, so ``ros2 bag play FILE.mcap`` and Foxglove read it); any other path becomes a ROS 2 bag
folder (``metadata.yaml`` plus one ``.mcap``), which must not exist yet.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..mapping.image import MapImage
from ..rotation import yaw_to_quaternion
from ..se2 import compose, inverse

__all__ = ["write_bag_out", "occupancy_grid_data"]


def occupancy_grid_data(m: MapImage) -> np.ndarray:
    """int8 (H*W,) ``OccupancyGrid.data``: 0..100 occupancy percent, -1 unknown, row-major from row 0."""
    p = np.asarray(m.occupancy, dtype=np.float64)
    out = np.full(p.shape, -1, dtype=np.int8)
    known = np.isfinite(p)
    out[known] = np.clip(np.rint(p[known] * 100.0), 0, 100).astype(np.int8)
    return out.reshape(-1)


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

    def grid(self, ns: int, frame: str, m: MapImage):
        h, w = m.shape
        info = self.t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(ns),
            resolution=float(m.resolution),
            width=int(w),
            height=int(h),
            origin=self.pose(*m.origin),
        )
        return self.t["nav_msgs/msg/OccupancyGrid"](
            header=self.header(ns, frame), info=info, data=occupancy_grid_data(m)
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
    map_frame: str = "map",
    odom_frame: str = "odom",
    base_frame: str = "base_link",
) -> Path:
    """Write the run as a ROS 2 MCAP bag; returns the path written.

    stamps: (n,) seconds; poses: (n, 3) the trajectory (base poses in the map frame).
    map_to_odom: (m, 3) poses of the odom frame in the map frame at ``map_to_odom_stamps`` (m,), or at
      ``stamps`` when those are None; None: computed as ``pose ⊕ odom⁻¹`` from ``odom_poses``, or the
      identity when there are none.
    odom_poses: (n, 3) odometry poses of the base at ``stamps``, published as ``odom → base``; optional.
    """
    path = Path(path)
    stamps, poses = _check_poses("trajectory", stamps, poses)
    if stamps.size == 0:
        raise ValueError("trajectory is empty")
    if odom_poses is not None:
        _, odom_poses = _check_poses("odometry", stamps, odom_poses)
    if map_to_odom is None:
        m2o_s = stamps
        m2o = compose(poses, inverse(odom_poses)) if odom_poses is not None else np.zeros((stamps.size, 3))
    else:
        m2o_s, m2o = _check_poses(
            "map_to_odom", stamps if map_to_odom_stamps is None else map_to_odom_stamps, map_to_odom
        )
    b = _Builder()
    first = _ns(min(stamps[0], m2o_s[0]) if m2o_s.size else stamps[0])
    last = _ns(stamps[-1])

    tf_items: list[tuple[int, int, object]] = []  # (ns, order, message)
    for s, p in zip(m2o_s, m2o):
        tf_items.append((_ns(s), 0, b.transform(_ns(s), map_frame, odom_frame, *p)))
    if odom_poses is not None:
        for s, p in zip(stamps, odom_poses):
            tf_items.append((_ns(s), 1, b.transform(_ns(s), odom_frame, base_frame, *p)))
    tf_items.sort(key=lambda x: (x[0], x[1]))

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
        _write(folder, b, occupancy, stamps, poses, tf_items, first, last, map_frame)
        if single:
            (mcap,) = folder.glob("*.mcap")
            mcap.replace(path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write bag: {err.strerror or err}") from err
    finally:
        if single:
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def _write(
    folder: Path, b: _Builder, m: MapImage, stamps, poses, tf_items, first: int, last: int, map_frame: str
) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.errors import WriterError

    try:
        with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            c_map = w.add_connection(
                "/map", "nav_msgs/msg/OccupancyGrid", typestore=b.ts, offered_qos_profiles=_latched()
            )
            c_path = w.add_connection(
                "/trajectory", "nav_msgs/msg/Path", typestore=b.ts, offered_qos_profiles=_latched()
            )
            c_tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=b.ts)
            w.write(c_map, first, b.ts.serialize_cdr(b.grid(last, map_frame, m), "nav_msgs/msg/OccupancyGrid"))
            w.write(c_path, first, b.ts.serialize_cdr(b.path(last, map_frame, stamps, poses), "nav_msgs/msg/Path"))
            tfm = b.t["tf2_msgs/msg/TFMessage"]
            for ns, _, tr in tf_items:
                w.write(c_tf, ns, b.ts.serialize_cdr(tfm(transforms=[tr]), "tf2_msgs/msg/TFMessage"))
    except WriterError as err:
        raise OutputError(f"{folder}: cannot write bag: {err}") from err
