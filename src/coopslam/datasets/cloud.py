"""3D point clouds to one planar scan: decoding ``sensor_msgs/PointCloud2`` and Livox ``CustomMsg``,
and the projection (like ``pointcloud_to_laserscan``, but with the lidar's full extrinsics).

Projection (:func:`project_cloud`, a pure function on arrays, usable by a simulator too):

1. every point is brought into the robot base frame with the lidar's full 3D extrinsic (rotation
   matrix from the TF quaternion, so a tilted or upside-down lidar is handled, not just its yaw);
2. optionally de-skewed: a point measured at time ``t_i`` is moved by the planar base motion between
   ``t_i`` and the scan stamp (given as samples of the base pose relative to the stamp, from odometry);
3. kept when its height above the floor is inside ``[min_height, max_height]``. **Floor assumption:**
   the floor is the plane ``z = 0`` of ``base_footprint`` (REP-120); the reader passes the height of the
   base frame above it (``floor_height``, from TF when ``base_footprint`` exists, else 0: the base
   frame's own ``z = 0`` is taken as the floor), and the base x-y plane is taken as parallel to the floor
   (no IMU tilt correction: on litter the robot may pitch a degree or two, about 3 cm at 1 m);
4. binned by bearing ``atan2(y, x)`` in the base frame, bins centred on ``-pi + i * increment``, 360°;
5. per bin, the mean planar range of the returns within ``cluster`` (12 cm) of the nearest one, inside
   ``[range_min, range_max)`` (the nearest alone would be biased towards the robot by the range noise);
   empty bins get ``+inf``
   (REP-117: no return), which every consumer treats as a no-hit.

Defaults, chosen for a hen house (aviary or floor system, wire mesh, feed and drinker lines, birds):

* ``min_height = 0.5`` m: above a standing laying hen (about 0.40–0.45 m at the head) and above
  the feed troughs, drinker lines and litter ridges that sit lower. Birds move and would print ghost
  obstacles into the map; the fixed structure (posts, aviary frames, walls, partition mesh, nest
  boxes) continues above 0.5 m. Birds perched on aviary tiers inside the band are not removed by this.
* ``max_height = 1.8`` m: below the top aviary tiers, roof trusses, hanging lamps, fans and
  ventilation ducts that are not obstacles for a ground robot and whose returns are sparse and noisy;
  still high enough that a tilted lidar sees walls and posts at a useful distance.
* ``angular_resolution = 0.5°`` (720 bins): wire mesh and thin posts give sparse returns; coarser
  bins collect more points each (a steadier nearest return), finer bins would leave mesh walls
  full of holes. At 10 m a 0.5° bin is 8.7 cm wide, comparable to 5–10 cm map cells.
* ``cluster = 0.12`` m: a face seen by tens of points per bin spreads over a few centimetres of range
  noise, and over more where it is seen obliquely or far away (a 0.5° bin at 20 m is 17 cm wide). The
  nearest return alone sits about two noise deviations short; a window of 8 cm still cut the far end
  walls short (house length 3.0 cm RMSE on the simulated small house against 0.6 cm at 12 cm, aisle
  and row lengths the same or better; RESULTS.md, 3D hen house). Returns from behind a mesh face
  (dividers, the centre partition) that fall inside the window are averaged in too; on the simulated
  house that did not widen the aisles (2.2 cm RMSE at 12 cm and at 8 cm).
* ``range_min = 0.3`` m: drops self-returns from the robot's body and mast and dust right at the window.
* ``range_max = 30`` m (or ``options.max_range``): houses are 12–25 m wide; far returns through dust and
  off mesh at grazing angles are the noisiest, and a long house is mapped while driving along it.

Per-point time fields understood (relative to the header stamp unless absolute): ``t`` (uint32 ns,
Ouster), ``time`` (float32 s, Velodyne / LIO-SAM), ``offset_time`` (uint32 ns, Livox driver 2),
``time_offset``, ``timestamp`` (float64 absolute seconds, Hesai/Robosense; absolute nanoseconds as
written by Livox ROS driver 2, told apart by magnitude). Integer fields are nanoseconds, float fields
seconds. Any point_step, field offsets, row padding and endianness are decoded with numpy structured
dtypes. Livox ``CustomMsg`` point arrays are decoded from the raw ROS 1 / CDR bytes with numpy: a
deserialised message holds one Python object per point (about 45 ms for 20k points, against 1 ms from
the bytes); the typestore's deserialiser is the fallback and the reference the tests compare against.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .tf import Transform

__all__ = [
    "CloudProjection",
    "CloudPoints",
    "project_cloud",
    "decode_pointcloud2",
    "decode_livox",
    "decode_livox_raw",
    "livox_types",
    "register_livox_types",
    "ros2_typestore",
    "LIVOX_MSGTYPES",
    "TIME_FIELDS",
    "DEFAULT_MIN_HEIGHT",
    "DEFAULT_MAX_HEIGHT",
    "DEFAULT_ANGULAR_RESOLUTION",
    "DEFAULT_RANGE_MIN",
    "DEFAULT_RANGE_MAX",
]

DEFAULT_MIN_HEIGHT = 0.5
DEFAULT_MAX_HEIGHT = 1.8
DEFAULT_ANGULAR_RESOLUTION = math.radians(0.5)
DEFAULT_RANGE_MIN = 0.3
DEFAULT_RANGE_MAX = 30.0

# -- Livox message definitions (livox_ros_driver2 and its predecessor livox_ros_driver) --------------

_CUSTOM_POINT_MSG = """\
uint32 offset_time
float32 x
float32 y
float32 z
uint8 reflectivity
uint8 tag
uint8 line
"""

_CUSTOM_MSG = """\
std_msgs/Header header
uint64 timebase
uint32 point_num
uint8 lidar_id
uint8[3] rsvd
{pkg}/CustomPoint[] points
"""

LIVOX_PACKAGES = ("livox_ros_driver2", "livox_ros_driver")
LIVOX_MSGTYPES = tuple(f"{p}/msg/CustomMsg" for p in LIVOX_PACKAGES)


def livox_types() -> dict:
    """rosbags type definitions of ``CustomMsg`` and ``CustomPoint`` of both Livox driver packages."""
    from rosbags.typesys import get_types_from_msg

    out: dict = {}
    for pkg in LIVOX_PACKAGES:
        out.update(get_types_from_msg(_CUSTOM_POINT_MSG, f"{pkg}/msg/CustomPoint"))
        out.update(get_types_from_msg(_CUSTOM_MSG.format(pkg=pkg), f"{pkg}/msg/CustomMsg"))
    return out


def register_livox_types(typestore) -> None:
    """Register the Livox types with a rosbags ``Typestore`` unless it has them already."""
    missing = {k: v for k, v in livox_types().items() if k not in typestore.fielddefs}
    if missing:
        typestore.register(missing)


def ros2_typestore():
    """rosbags' ROS 2 Humble typestore with the Livox types registered, for bags with Livox clouds."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    register_livox_types(ts)
    return ts


# -- decoded clouds -----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CloudPoints:
    """Finite points of one cloud, in the sensor frame.

    xyz: float64 (n, 3). times: float64 (n,) seconds relative to the header stamp, or None.
    intensity: float64 (n,) or None. dropped: points removed for a non-finite coordinate.
    """

    xyz: np.ndarray
    times: np.ndarray | None
    intensity: np.ndarray | None
    dropped: int = 0

    def __len__(self) -> int:
        return int(self.xyz.shape[0])


_PF_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_PF_SIZES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 8: 8}
# Per-point time fields, in order of preference.
TIME_FIELDS = ("t", "time", "offset_time", "time_offset", "timestamp")
_INTENSITY_FIELDS = ("intensity", "reflectivity")


def _finish(xyz: np.ndarray, times: np.ndarray | None, intensity: np.ndarray | None) -> CloudPoints:
    ok = np.isfinite(xyz).all(axis=1)
    if times is not None:
        ok &= np.isfinite(times)
    dropped = int(ok.size - np.count_nonzero(ok))
    if dropped:
        xyz = xyz[ok]
        times = times[ok] if times is not None else None
        intensity = intensity[ok] if intensity is not None else None
    return CloudPoints(xyz, times, intensity, dropped)


def _relative_times(name: str, raw: np.ndarray, stamp: float) -> np.ndarray:
    """Seconds relative to the header stamp from a per-point time field."""
    is_int = raw.dtype.kind in "iu"
    v = raw.astype(np.float64)
    if v.size == 0:
        return v
    mag = float(np.median(np.abs(v)))
    if is_int:
        v = v * 1e-9
        absolute = mag > 1e15  # nanoseconds since the epoch
    elif name == "timestamp":
        absolute = True
        if mag > 1e12:  # Livox driver 2 writes absolute nanoseconds as float64
            v = v * 1e-9
    else:
        absolute = mag > 1e6 and stamp > 1e6
    if absolute:
        rel = v - stamp
        # A "timestamp" that is in fact relative (sim time, or a driver's own convention).
        if name == "timestamp" and float(np.median(np.abs(rel))) > 60.0 and float(np.median(np.abs(v))) < 60.0:
            return v
        return rel
    return v


def decode_pointcloud2(msg, stamp: float | None = None) -> CloudPoints:
    """Points of a deserialised ``sensor_msgs/PointCloud2`` (any layout); ``ValueError`` when malformed.

    ``stamp``: the header stamp in seconds (for absolute per-point times); read from ``msg`` if None.
    """
    if stamp is None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    fields = {f.name: f for f in msg.fields}
    for axis in ("x", "y", "z"):
        if axis not in fields:
            raise ValueError(f"PointCloud2 has no {axis!r} field (fields: {', '.join(fields) or 'none'})")
    height, width = int(msg.height), int(msg.width)
    step, row_step = int(msg.point_step), int(msg.row_step)
    n = height * width
    order = ">" if msg.is_bigendian else "<"
    wanted = ["x", "y", "z"]
    tname = next((f for f in TIME_FIELDS if f in fields), None)
    iname = next((f for f in _INTENSITY_FIELDS if f in fields), None)
    wanted += [f for f in (tname, iname) if f is not None]
    names, formats, offsets = [], [], []
    for name in wanted:
        f = fields[name]
        if f.datatype not in _PF_TYPES:
            raise ValueError(f"PointCloud2 field {name!r} has unknown datatype {f.datatype}")
        if int(f.offset) + _PF_SIZES[f.datatype] > step:
            raise ValueError(f"PointCloud2 field {name!r} at offset {f.offset} lies outside point_step {step}")
        names.append(name)
        formats.append(order + _PF_TYPES[f.datatype])
        offsets.append(int(f.offset))
    if n == 0:
        empty = np.zeros((0, 3))
        return CloudPoints(empty, np.zeros(0) if tname else None, np.zeros(0) if iname else None, 0)
    if step <= 0 or row_step < width * step:
        raise ValueError(f"PointCloud2 point_step {step} / row_step {row_step} do not fit width {width}")
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size < height * row_step - (row_step - width * step):
        raise ValueError(f"PointCloud2 data holds {data.size} bytes, {height}x{row_step} expected")
    if row_step == width * step:
        buf = data[: n * step]
    else:
        padded = np.zeros(height * row_step, dtype=np.uint8)
        padded[: min(data.size, padded.size)] = data[: padded.size]
        buf = np.ascontiguousarray(padded.reshape(height, row_step)[:, : width * step]).reshape(-1)
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    arr = np.frombuffer(buf, dtype=dt, count=n)
    xyz = np.empty((n, 3))
    xyz[:, 0] = arr["x"]
    xyz[:, 1] = arr["y"]
    xyz[:, 2] = arr["z"]
    times = _relative_times(tname, arr[tname], stamp) if tname else None
    intensity = arr[iname].astype(np.float64) if iname else None
    return _finish(xyz, times, intensity)


_LIVOX_DTYPE = {
    stride: np.dtype(
        {
            "names": ["offset_time", "x", "y", "z", "reflectivity", "tag", "line"],
            "formats": ["<u4", "<f4", "<f4", "<f4", "u1", "u1", "u1"],
            "offsets": [0, 4, 8, 12, 16, 17, 18],
            "itemsize": stride,
        }
    )
    for stride in (19, 20)
}


def _livox_points(pts: np.ndarray, timebase: int, stamp_ns: int) -> CloudPoints:
    xyz = np.empty((pts.shape[0], 3))
    xyz[:, 0] = pts["x"]
    xyz[:, 1] = pts["y"]
    xyz[:, 2] = pts["z"]
    base = (timebase - stamp_ns) * 1e-9 if timebase else 0.0
    times = base + pts["offset_time"].astype(np.float64) * 1e-9
    return _finish(xyz, times, pts["reflectivity"].astype(np.float64))


def decode_livox(msg) -> CloudPoints:
    """Points of a deserialised Livox ``CustomMsg``; times relative to the header stamp
    (``timebase + offset_time``; ``offset_time`` alone when ``timebase`` is 0)."""
    pts = msg.points
    n = len(pts)
    arr = np.zeros(n, dtype=_LIVOX_DTYPE[20])
    if n:
        arr["offset_time"] = [p.offset_time for p in pts]
        arr["x"] = [p.x for p in pts]
        arr["y"] = [p.y for p in pts]
        arr["z"] = [p.z for p in pts]
        arr["reflectivity"] = [p.reflectivity for p in pts]
    stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    return _livox_points(arr, int(msg.timebase), stamp_ns)


def decode_livox_raw(raw: bytes | memoryview, cdr: bool) -> tuple[int, str, CloudPoints] | None:
    """Fast path: ``(stamp_ns, frame_id, points)`` of a serialised ``CustomMsg`` (ROS 1 or
    little-endian CDR), or None when the bytes do not have the expected layout (use the typestore)."""
    b = memoryview(raw).cast("B")
    try:
        if cdr:
            if len(b) < 4 or b[1] != 1:  # CDR_LE encapsulation only
                return None
            o = 4
            sec, nsec, slen = struct.unpack_from("<iII", b, o)
            p = 12  # offsets below are relative to o (CDR aligns relative to the payload start)
            frame = bytes(b[o + p : o + p + slen - 1]).decode()
            p += slen
            p = (p + 7) & ~7
            timebase, point_num = struct.unpack_from("<QI", b, o + p)
            p += 12 + 1 + 3
            p = (p + 3) & ~3
            (count,) = struct.unpack_from("<I", b, o + p)
            p += 4
            start, stride = o + p, 20
        else:
            _seq, sec, nsec, slen = struct.unpack_from("<IIII", b, 0)
            p = 16
            frame = bytes(b[p : p + slen]).decode()
            p += slen
            timebase, point_num = struct.unpack_from("<QI", b, p)
            p += 12 + 1 + 3
            (count,) = struct.unpack_from("<I", b, p)
            start, stride = p + 4, 19
    except (struct.error, UnicodeDecodeError, ValueError):
        return None
    need = count * stride
    have = len(b) - start
    if count != point_num and point_num != 0:
        return None
    if have < need - (stride - 19) or have > need + 8:
        return None
    seg = bytes(b[start : start + need])
    if len(seg) < need:
        seg += bytes(need - len(seg))
    pts = np.frombuffer(seg, dtype=_LIVOX_DTYPE[stride], count=count)
    stamp_ns = int(sec) * 1_000_000_000 + int(nsec)
    return stamp_ns, frame, _livox_points(pts, int(timebase), stamp_ns)


# -- projection ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CloudProjection:
    """Parameters of :func:`project_cloud`; heights in metres above the floor, angles in radians."""

    min_height: float = DEFAULT_MIN_HEIGHT
    max_height: float = DEFAULT_MAX_HEIGHT
    angular_resolution: float = DEFAULT_ANGULAR_RESOLUTION
    range_min: float = DEFAULT_RANGE_MIN
    range_max: float = DEFAULT_RANGE_MAX
    cluster: float = 0.12  # m: returns this close behind a bin's nearest are averaged with it (0: nearest)

    def __post_init__(self) -> None:
        for name in ("min_height", "max_height", "angular_resolution", "range_min", "range_max", "cluster"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"cloud projection {name} must be a finite number, got {v!r}")
        if self.max_height <= self.min_height:
            raise ConfigError(f"max_height ({self.max_height}) must be above min_height ({self.min_height})")
        if not (0.0 < self.angular_resolution <= math.pi / 4):
            raise ConfigError(f"angular resolution must be in (0, pi/4] rad, got {self.angular_resolution}")
        if not (0.0 <= self.range_min < self.range_max):
            raise ConfigError(f"need 0 <= range_min < range_max, got {self.range_min}, {self.range_max}")

    @classmethod
    def from_options(cls, options) -> CloudProjection:
        """From a :class:`~coopslam.datasets.options.DatasetOptions` (None fields keep the defaults)."""
        kw = {}
        if options.min_height is not None:
            kw["min_height"] = float(options.min_height)
        if options.max_height is not None:
            kw["max_height"] = float(options.max_height)
        if options.cloud_angular_resolution is not None:
            kw["angular_resolution"] = float(options.cloud_angular_resolution)
        if options.max_range is not None:
            kw["range_max"] = float(options.max_range)
        return cls(**kw)

    @property
    def n_bins(self) -> int:
        return max(8, int(round(2.0 * math.pi / self.angular_resolution)))

    @property
    def angle_increment(self) -> float:
        return 2.0 * math.pi / self.n_bins

    @property
    def angle_min(self) -> float:
        return -math.pi


def _as_matrix(extrinsic) -> np.ndarray:
    if extrinsic is None:
        return np.eye(4)
    if isinstance(extrinsic, Transform):
        return extrinsic.matrix()
    m = np.asarray(extrinsic, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"extrinsic must be a Transform or a (4, 4) matrix, got shape {m.shape}")
    return m


def project_cloud(
    points,
    times=None,
    extrinsic=None,
    projection: CloudProjection | None = None,
    *,
    motion: tuple[np.ndarray, np.ndarray] | None = None,
    floor_height: float = 0.0,
) -> np.ndarray:
    """Planar scan of a 3D cloud: ranges float64 (``projection.n_bins``,), beam ``i`` at
    ``-pi + i * projection.angle_increment`` in the base frame, ``+inf`` where a bin has no return.

    points: (n, 3) in the lidar frame (non-finite rows are ignored).
    times: (n,) seconds relative to the scan stamp, or None; used only with ``motion``.
    extrinsic: pose of the lidar in the base frame, a :class:`~coopslam.datasets.tf.Transform` or (4, 4).
    motion: ``(t (k,), poses (k, 3))``: base poses ``(x, y, theta)`` at times ``t`` (seconds, relative to
      the stamp) expressed in the base frame at the stamp; each point is moved from its own time to the
      stamp (de-skew). Interpolated linearly, held constant outside ``t``.
    floor_height: height of the base frame's origin above the floor (metres).
    """
    proj = projection or CloudProjection()
    m = _as_matrix(extrinsic)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    with np.errstate(invalid="ignore", over="ignore"):
        q = p @ m[:3, :3].T + m[:3, 3]
        h = q[:, 2] + floor_height
        keep = (h >= proj.min_height) & (h <= proj.max_height) & np.isfinite(q[:, 0]) & np.isfinite(q[:, 1])
    x, y = q[keep, 0], q[keep, 1]
    if motion is not None and times is not None and x.size:
        t = np.asarray(times, dtype=np.float64).reshape(-1)[keep]
        mt = np.asarray(motion[0], dtype=np.float64).reshape(-1)
        mp = np.asarray(motion[1], dtype=np.float64).reshape(-1, 3)
        if mt.size:
            th = np.unwrap(mp[:, 2])
            ox = np.interp(t, mt, mp[:, 0])
            oy = np.interp(t, mt, mp[:, 1])
            ot = np.interp(t, mt, th)
            c, s = np.cos(ot), np.sin(ot)
            x, y = ox + c * x - s * y, oy + s * x + c * y
    r = np.hypot(x, y)
    ok = (r >= proj.range_min) & (r < proj.range_max)
    r = r[ok]
    n = proj.n_bins
    out = np.full(n, np.inf)
    if r.size:
        a = np.arctan2(y[ok], x[ok])
        bins = np.rint((a + math.pi) / proj.angle_increment).astype(np.int64) % n
        np.minimum.at(out, bins, r)
        if proj.cluster > 0.0:
            # the mean of the returns within `cluster` of the nearest: the nearest of several noisy returns
            # alone sits range noise too close (about 2-3 cm for a Mid-360 face seen by tens of points)
            near = r <= out[bins] + proj.cluster
            cnt = np.bincount(bins[near], minlength=n)
            tot = np.bincount(bins[near], weights=r[near], minlength=n)
            has = cnt > 0
            out[has] = tot[has] / cnt[has]
    return out
