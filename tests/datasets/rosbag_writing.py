"""Test helpers: build ROS messages with rosbags' typestores and write them with rosbags' writers.

``write_bag(path, storage, messages)`` writes ``(topic, msgtype, t_ns, msg)`` items into a ROS 1 bag
(``storage="ros1"``) or a ROS 2 bag folder (``"sqlite3"`` or ``"mcap"``) and returns the path to read.
Builders take a :class:`Msgs` (a typestore with the Livox and tf2 types registered) so one test can
write the same content into each storage.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from coopslam.datasets.cloud import register_livox_types
from coopslam.rotation import yaw_to_quaternion

STORAGES = ("ros1", "sqlite3", "mcap")


class Msgs:
    """Message builders for ROS 1 (``ros1=True``) or ROS 2 typestores."""

    def __init__(self, ros1: bool) -> None:
        self.ros1 = ros1
        self.ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if "tf2_msgs/msg/TFMessage" not in self.ts.fielddefs:
            self.ts.register(
                get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
            )
        register_livox_types(self.ts)

    def T(self, name: str):
        return self.ts.types[name]

    def time(self, t_ns: int):
        return self.T("builtin_interfaces/msg/Time")(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))

    def header(self, t_ns: int, frame: str, seq: int = 0):
        H = self.T("std_msgs/msg/Header")
        if self.ros1:
            return H(seq=seq, stamp=self.time(t_ns), frame_id=frame)
        return H(stamp=self.time(t_ns), frame_id=frame)

    def laserscan(
        self, t_ns, frame, ranges, angle_min=-math.pi / 2, angle_increment=None, range_min=0.1, range_max=30.0
    ):
        ranges = np.asarray(ranges, dtype=np.float32)
        if angle_increment is None:
            angle_increment = math.pi / (len(ranges) - 1)
        return self.T("sensor_msgs/msg/LaserScan")(
            header=self.header(t_ns, frame),
            angle_min=float(angle_min),
            angle_max=float(angle_min + angle_increment * (len(ranges) - 1)),
            angle_increment=float(angle_increment),
            time_increment=0.0,
            scan_time=0.1,
            range_min=float(range_min),
            range_max=float(range_max),
            ranges=ranges,
            intensities=np.zeros(0, dtype=np.float32),
        )

    def quat(self, q):
        return self.T("geometry_msgs/msg/Quaternion")(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))

    def vec(self, v):
        return self.T("geometry_msgs/msg/Vector3")(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def odometry(self, t_ns, x, y, yaw, frame="odom", child="base_link"):
        P = self.T("geometry_msgs/msg/Point")
        pose = self.T("geometry_msgs/msg/Pose")(
            position=P(x=float(x), y=float(y), z=0.0), orientation=self.quat(yaw_to_quaternion(yaw))
        )
        twist = self.T("geometry_msgs/msg/Twist")(linear=self.vec((0, 0, 0)), angular=self.vec((0, 0, 0)))
        return self.T("nav_msgs/msg/Odometry")(
            header=self.header(t_ns, frame),
            child_frame_id=child,
            pose=self.T("geometry_msgs/msg/PoseWithCovariance")(pose=pose, covariance=np.zeros(36)),
            twist=self.T("geometry_msgs/msg/TwistWithCovariance")(twist=twist, covariance=np.zeros(36)),
        )

    def transform(self, t_ns, parent, child, xyz, quat):
        tr = self.T("geometry_msgs/msg/Transform")(translation=self.vec(xyz), rotation=self.quat(quat))
        return self.T("geometry_msgs/msg/TransformStamped")(
            header=self.header(t_ns, parent), child_frame_id=child, transform=tr
        )

    def tf(self, *transforms):
        return self.T("tf2_msgs/msg/TFMessage")(transforms=list(transforms))

    def pointcloud2(self, t_ns, frame, points: np.ndarray, *, height=1, row_pad=0, big_endian=False):
        """A cloud from a numpy structured array (its field names, offsets and itemsize are the layout)."""
        F = self.T("sensor_msgs/msg/PointField")
        codes = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}
        dt = points.dtype
        fields = []
        for name in dt.names:
            fdt, off = dt.fields[name][:2]
            fields.append(F(name=name, offset=off, datatype=codes[fdt.base.str[1:]], count=1))
        arr = points.astype(dt.newbyteorder(">" if big_endian else "<"))
        n = len(arr)
        width = n // height if n else 0
        step = dt.itemsize
        rows = arr.tobytes()
        if row_pad:
            rows = b"".join(rows[r * width * step : (r + 1) * width * step] + b"\xee" * row_pad for r in range(height))
        return self.T("sensor_msgs/msg/PointCloud2")(
            header=self.header(t_ns, frame),
            height=height if n else 1,
            width=width,
            fields=fields,
            is_bigendian=big_endian,
            point_step=step,
            row_step=width * step + row_pad,
            data=np.frombuffer(rows, dtype=np.uint8).copy(),
            is_dense=False,
        )

    def livox(self, t_ns, frame, xyz, offset_ns, timebase=None, pkg="livox_ros_driver2"):
        P = self.T(f"{pkg}/msg/CustomPoint")
        pts = [
            P(offset_time=int(o), x=float(p[0]), y=float(p[1]), z=float(p[2]), reflectivity=7, tag=0, line=i % 4)
            for i, (p, o) in enumerate(zip(xyz, offset_ns))
        ]
        return self.T(f"{pkg}/msg/CustomMsg")(
            header=self.header(t_ns, frame),
            timebase=int(t_ns if timebase is None else timebase),
            point_num=len(pts),
            lidar_id=0,
            rsvd=np.zeros(3, dtype=np.uint8),
            points=pts,
        )


def rpy_quat(roll: float, pitch: float, yaw: float):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def write_bag(path: Path, storage: str, messages, msgs: Msgs | None = None) -> Path:
    """Write ``(topic, msgtype, t_ns, msg)`` items; returns the bag path (file for ROS 1, folder for ROS 2)."""
    msgs = msgs or Msgs(storage == "ros1")
    ts = msgs.ts
    path = Path(path)
    conns: dict[tuple[str, str], object] = {}
    if storage == "ros1":
        from rosbags.rosbag1 import Writer

        path = path.with_suffix(".bag")
        with Writer(path) as w:
            for topic, msgtype, t_ns, msg in messages:
                key = (topic, msgtype)
                if key not in conns:
                    conns[key] = w.add_connection(topic, msgtype, typestore=ts)
                w.write(conns[key], int(t_ns), ts.serialize_ros1(msg, msgtype))
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        for topic, msgtype, t_ns, msg in messages:
            key = (topic, msgtype)
            if key not in conns:
                conns[key] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[key], int(t_ns), ts.serialize_cdr(msg, msgtype))
    return path
