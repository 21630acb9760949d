"""Simulate a hen-house run in 3D and write it as a ROS 2 bag, as a Livox Mid-360 robot records it.

Same house, route, movers and wheel odometry as :func:`~coopslam.sim.run.simulate_henhouse` with the
same parameters and seed (the same four random streams, spawned in the same order: movers, sensor,
odometry, path placement); the sensor is the 3D lidar of :mod:`coopslam.sim.mid360` in the extruded house of
:mod:`coopslam.sim.world3d`. Outputs in ``out_dir``:

* ``henhouse3d/``: a ROS 2 bag (``storage`` ``"mcap"`` or ``"sqlite3"``) with
  ``/livox/lidar`` (``sensor_msgs/PointCloud2`` with fields x, y, z, intensity (float32), offset_time
  (uint32 ns from the header stamp), tag, line (uint8); or with ``fmt="livox"`` a
  ``livox_ros_driver2/msg/CustomMsg``, ``timebase`` = the header stamp), frame ``livox_frame``, header
  stamp = the time of the frame's first point, written when the frame ends; ``/odom``
  (``nav_msgs/Odometry`` odom → base_link, one per frame stamp); ``/tf`` (odom → base_link, the same
  poses) and ``/tf_static`` (base_link → livox_frame: the mount, pitched). base_link lies on the floor.
* ``groundtruth.tum`` and ``truth.yaml`` as the 2D simulator writes them (frame stamps).

Stamps: frame ``k`` at ``start_stamp + k / rate`` (``start_stamp`` 0 is taken as 1 s: a header stamp of
0 means "unset" to ROS readers). Same parameters and seed → the same messages.
"""

from __future__ import annotations

import shutil
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ..datasets.cloud import ros2_typestore
from ..errors import ConfigError, OutputError
from ..evaluation.truth import write_truth
from ..io.tum import write_tum
from ..progress import SILENT, Progress
from ..rotation import matrix_to_quat, yaw_to_quaternion
from ..se2 import relative, wrap_angle
from ..types import Trajectory
from .henhouse import Henhouse
from .mid360 import Frame, Mid360Params, extrinsic_matrix, pattern, scan_frame
from .odometry import simulate_odometry
from .params import SimulationParams
from .run import henhouse_truth, path_offset, plan_route, prepare_run
from .world3d import House3DParams, extrude_henhouse

__all__ = ["Simulation3DResult", "simulate_henhouse_3d", "livox_cdr", "BAG_NAME", "LIDAR_TOPIC", "LIDAR_FRAME"]

BAG_NAME = "henhouse3d"
LIDAR_TOPIC = "/livox/lidar"
LIDAR_FRAME = "livox_frame"
ODOM_FRAME, BASE_FRAME = "odom", "base_link"
ZERO_STAMP = 1.0  # s: the first stamp when start_stamp is 0


@dataclass(frozen=True)
class Simulation3DResult:
    bag: Path
    groundtruth: Path
    truth: Path
    n_frames: int
    n_points: int  # points written, all frames
    distance: float  # metres driven (the whole route, also when fewer frames are written)
    duration: float  # seconds between the first and the last frame stamp
    min_clearance: float


class _Msgs:
    """ROS 2 message builders over a typestore."""

    def __init__(self, ts) -> None:
        self.ts = ts
        self.T = ts.types

    def header(self, t_ns: int, frame: str):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def vec(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q):
        return self.T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))

    def transform(self, t_ns, parent, child, xyz, q):
        tr = self.T["geometry_msgs/msg/Transform"](translation=self.vec(xyz), rotation=self.quat(q))
        return self.T["geometry_msgs/msg/TransformStamped"](header=self.header(t_ns, parent), child_frame_id=child,
                                                           transform=tr)

    def tf(self, *transforms):
        return self.T["tf2_msgs/msg/TFMessage"](transforms=list(transforms))

    def odometry(self, t_ns, pose, tv, rv):
        P = self.T["geometry_msgs/msg/Point"]
        q = yaw_to_quaternion(pose[2])
        p = self.T["geometry_msgs/msg/Pose"](position=P(x=float(pose[0]), y=float(pose[1]), z=0.0),
                                              orientation=self.quat(q))
        tw = self.T["geometry_msgs/msg/Twist"](linear=self.vec((tv, 0, 0)), angular=self.vec((0, 0, rv)))
        return self.T["nav_msgs/msg/Odometry"](
            header=self.header(t_ns, ODOM_FRAME),
            child_frame_id=BASE_FRAME,
            pose=self.T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
            twist=self.T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)),
        )

    def pointcloud2(self, t_ns: int, frame: Frame):
        F = self.T["sensor_msgs/msg/PointField"]
        arr = np.zeros(len(frame), dtype=_PC2_DTYPE)
        arr["x"], arr["y"], arr["z"] = frame.xyz[:, 0], frame.xyz[:, 1], frame.xyz[:, 2]
        arr["intensity"] = frame.reflectivity
        arr["offset_time"] = frame.offset_ns
        arr["line"] = frame.line
        fields = [F(name=name, offset=_PC2_DTYPE.fields[name][1], datatype=code, count=1)
                  for name, code in _PC2_CODES.items()]
        return self.T["sensor_msgs/msg/PointCloud2"](
            header=self.header(t_ns, LIDAR_FRAME), height=1, width=len(frame), fields=fields, is_bigendian=False,
            point_step=_PC2_DTYPE.itemsize, row_step=_PC2_DTYPE.itemsize * len(frame),
            data=np.frombuffer(arr.tobytes(), dtype=np.uint8), is_dense=True,
        )


_PC2_DTYPE = np.dtype({"names": ["x", "y", "z", "intensity", "offset_time", "tag", "line"],
                       "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "u1", "u1"],
                       "offsets": [0, 4, 8, 12, 16, 20, 21], "itemsize": 24})
_PC2_CODES = {"x": 7, "y": 7, "z": 7, "intensity": 7, "offset_time": 6, "tag": 2, "line": 2}
_LIVOX_POINT = np.dtype({"names": ["offset_time", "x", "y", "z", "reflectivity", "tag", "line"],
                         "formats": ["<u4", "<f4", "<f4", "<f4", "u1", "u1", "u1"],
                         "offsets": [0, 4, 8, 12, 16, 17, 18], "itemsize": 20})


def livox_cdr(stamp_ns: int, frame_id: str, timebase: int, frame: Frame, lidar_id: int = 0) -> bytes:
    """A ``livox_ros_driver2/msg/CustomMsg`` serialised as little-endian CDR, built with numpy (the
    typestore's serialiser takes one Python object per point); the same bytes as the typestore's."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    name = frame_id.encode() + b"\0"
    head = struct.pack("<iII", sec, nsec, len(name)) + name
    head += b"\0" * ((-len(head)) % 8)
    n = len(frame)
    head += struct.pack("<QIB3xI", int(timebase), n, lidar_id, n)
    pts = np.zeros(n, dtype=_LIVOX_POINT)
    pts["offset_time"] = frame.offset_ns
    pts["x"], pts["y"], pts["z"] = frame.xyz[:, 0], frame.xyz[:, 1], frame.xyz[:, 2]
    pts["reflectivity"] = frame.reflectivity
    pts["line"] = frame.line
    body = pts.tobytes()
    if n:
        body = body[:-1]  # no padding after the last point
    return b"\x00\x01\x00\x00" + head + body


def _prepare_bag_dir(path: Path) -> None:
    """Remove an earlier bag at ``path`` (a folder of bag files only); OutputError for anything else."""
    if not path.exists():
        return
    if not path.is_dir():
        raise OutputError(f"{path}: exists and is not a bag folder")
    files = list(path.iterdir())
    if not all(f.is_file() and (f.name == "metadata.yaml" or f.suffix in (".mcap", ".db3")) for f in files):
        raise OutputError(f"{path}: exists and holds files other than a bag's; remove it or choose another folder")
    try:
        shutil.rmtree(path)
    except OSError as err:
        raise OutputError(f"{path}: cannot remove the earlier bag: {err.strerror or err}") from err


def simulate_henhouse_3d(
    params: SimulationParams,
    out_dir: str | Path,
    rng: np.random.Generator | int = 0,
    *,
    fmt: Literal["pointcloud2", "livox"] = "pointcloud2",
    storage: Literal["mcap", "sqlite3"] = "mcap",
    frames: int | None = None,
    lidar: Mid360Params | None = None,
    house3d: House3DParams | None = None,
    progress: Progress = SILENT,
) -> Simulation3DResult:
    """Simulate the run in 3D and write the bag, ground truth and truth file into ``out_dir``.

    rng: a generator, or an int seed (recorded in the truth file). frames: write only the first
    ``frames`` frames (None: the whole route). lidar, house3d: the pattern/mount and the heights
    (None: defaults). progress: counts the frames written, towards their total (:mod:`coopslam.progress`)."""
    from rosbags.rosbag2 import StoragePlugin, Writer


    if fmt not in ("pointcloud2", "livox"):
        raise ConfigError(f"unknown cloud format {fmt!r} (choose pointcloud2 or livox)")
    if storage not in ("mcap", "sqlite3"):
        raise ConfigError(f"unknown bag storage {storage!r} (choose mcap or sqlite3)")
    if frames is not None and frames < 1:
        raise ConfigError(f"frames must be at least 1, got {frames}")
    lidar = lidar or Mid360Params()
    sensor = params.sensor
    period = 1.0 / sensor.rate_hz
    if lidar.frame_time > period + 1e-12:
        raise ConfigError(f"a frame of {lidar.frame_time} s does not fit the frame period {period} s (rate_hz)")
    seed, (rng_world, rng_sensor, rng_odom, rng_place), out = prepare_run(rng, out_dir)

    house = Henhouse(params.layout)
    offset = path_offset(params, rng_place)
    route, gap = plan_route(house, params, offset)
    speed = params.path.speed
    true_house = route.sample(speed, sensor.rate_hz)
    world = extrude_henhouse(house, house3d, rng_world)
    start = true_house[0]
    truth_poses = relative(start, true_house)
    odom = simulate_odometry(truth_poses, params.odometry, rng_odom)
    n = true_house.shape[0] if frames is None else min(frames, true_house.shape[0])
    t0 = params.start_stamp or ZERO_STAMP
    stamps = t0 + np.arange(n) * period
    stamp_ns = np.rint(stamps * 1e9).astype(np.int64)
    steps = relative(odom[: n - 1], odom[1:n])
    tv = np.concatenate(([0.0], np.hypot(steps[:, 0], steps[:, 1]) / period))
    rv = np.concatenate(([0.0], steps[:, 2] / period))
    ex = extrinsic_matrix(lidar, sensor)
    frame_ns = int(round(lidar.frame_time * 1e9))

    bag = out / BAG_NAME
    _prepare_bag_dir(bag)
    ts = ros2_typestore()
    m = _Msgs(ts)
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    cloud_type = "sensor_msgs/msg/PointCloud2" if fmt == "pointcloud2" else "livox_ros_driver2/msg/CustomMsg"
    total = 0
    try:
        with Writer(bag, version=9, storage_plugin=plugin) as w:
            c_static = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts)
            c_tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
            c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
            c_cloud = w.add_connection(LIDAR_TOPIC, cloud_type, typestore=ts)

            def put(conn, t_ns, msg, msgtype):
                w.write(conn, int(t_ns), ts.serialize_cdr(msg, msgtype))

            mount = m.transform(stamp_ns[0], BASE_FRAME, LIDAR_FRAME, ex[:3, 3], matrix_to_quat(ex[:3, :3]))
            put(c_static, stamp_ns[0], m.tf(mount), "tf2_msgs/msg/TFMessage")
            progress.reset(total=n)
            for k in range(n):
                t_ns = int(stamp_ns[k])
                put(c_odom, t_ns, m.odometry(t_ns, odom[k], tv[k], rv[k]), "nav_msgs/msg/Odometry")
                base = m.transform(t_ns, ODOM_FRAME, BASE_FRAME, (odom[k, 0], odom[k, 1], 0.0),
                                 yaw_to_quaternion(odom[k, 2]))
                put(c_tf, t_ns, m.tf(base), "tf2_msgs/msg/TFMessage")
                dirs, offs, line = pattern(lidar, k, period)
                poses = route.poses(speed * (k * period + offs))
                fr = scan_frame(world, poses, dirs, offs, line, ex, sensor, k * period + lidar.frame_time / 2,
                                rng_sensor)
                total += len(fr)
                if fmt == "pointcloud2":
                    put(c_cloud, t_ns + frame_ns, m.pointcloud2(t_ns, fr), cloud_type)
                else:
                    w.write(c_cloud, t_ns + frame_ns, livox_cdr(t_ns, LIDAR_FRAME, t_ns, fr))
                progress.update()
    except BaseException as err:
        shutil.rmtree(bag, ignore_errors=True)  # a partial bag would read as a shorter run
        if isinstance(err, OSError):
            raise OutputError(f"{bag}: cannot write the bag: {err.strerror or err}") from err
        raise

    gt_path = out / "groundtruth.tum"
    gt = truth_poses[:n]
    write_tum(gt_path, Trajectory(stamps, np.column_stack((gt[:, :2], wrap_angle(gt[:, 2])))))
    files = {"log": bag.name, "groundtruth": gt_path.name}
    truth = henhouse_truth(house, start, params, None if seed is None else int(seed), files, route)
    truth_path = write_truth(out / "truth.yaml", truth)
    return Simulation3DResult(bag, gt_path, truth_path, n, total, route.distance, float(stamps[-1] - stamps[0]), gap)
