"""ROS bags as a :class:`~coopslam.datasets.base.Dataset`: ROS 1 ``.bag`` and ROS 2 bags (a bag folder,
or a single ``.db3`` / ``.mcap`` file), all read through ``rosbags.highlevel.AnyReader``.

Scans come from one topic of type ``sensor_msgs/LaserScan``, ``sensor_msgs/PointCloud2`` or Livox
``livox_ros_driver2/CustomMsg`` (clouds are projected to a planar scan, see :mod:`.cloud`). Frames
follow REP-105 (``map → odom → base_link``/``base_footprint`` ``→`` sensor):

* **Scan stamp**: the message header stamp (the bag's receive time only when the header stamp is 0).
* **Laser mount** (``Scan.laser_offset``): the planar pose ``(x, y, yaw)`` of the scan's frame in the
  base frame from TF (``/tf_static`` and ``/tf``, chains of any length). An upside-down laser (its z axis
  pointing down) has its beams reversed so the scan stays counter-clockwise; a laser tilted by more
  than 2° is projected as if level, with a note. Clouds are projected in the base frame with the full 3D
  extrinsics, so their ``laser_offset`` is the identity.
* **Odometry** (``Scan.odom``): the odom pose of the base frame at the scan stamp, interpolated (linear in
  x, y and heading) between ``nav_msgs/Odometry`` messages (their header stamps; their
  ``child_frame_id`` moved to the base frame through TF if it differs), or, when the bag has no odometry
  topic, from the ``odom → base`` transform in ``/tf``. Scans more than :data:`ODOM_HOLD` seconds outside
  the odometry's time span are skipped (noted). No odometry at all: ``Scan.odom`` is None and
  ``stats.notes`` says so (the pipeline then falls back to laser odometry).
* **Choices**: the scan topic, odometry topic and base frame are found automatically when there is one
  candidate; otherwise ``options.scan_topic`` / ``odom_topic`` / ``base_frame`` decide, and an
  ambiguous or unknown choice raises :class:`~coopslam.errors.InputError` listing the candidates.
  ``odom_topic`` may also be ``"tf"`` (odometry from ``odom → base`` in TF) or ``"none"``.
  The base frame is the odometry's ``child_frame_id``, else the child of ``odom`` in ``/tf``, else
  ``base_footprint`` or ``base_link`` (the one nearer the TF root), else the root of the laser's rigid
  (all-static) TF tree; with no TF at all the scans stay in the laser frame (noted).

Reading is two passes over the bag: the first reads only TF and odometry (small messages, kept in
compact arrays), the second streams the scan topic one message at a time, so memory does not grow with
the number of scans. Scans whose stamp is not after the previous scan's are skipped and counted
(``stats.skipped_backwards_stamps`` / ``skipped_duplicate_stamps``); one warning on the
``coopslam.datasets`` logger reports them when iteration ends. LaserScan beams that are NaN, negative or
below ``range_min`` are counted in ``stats.invalid_beams``, beams at or beyond ``range_max`` (or inf) in
``stats.max_range_beams``; cloud points with a non-finite coordinate are dropped and counted in a note.

**Bags that rosbags cannot open.** rosbags' ROS 1 reader requires every index-data record's stored size
to equal 12 bytes per entry. Bags written by ROS C Turtle (rosbag before 1.1.15, 2010) stored a wrong
size there; ROS's own ``rosbag`` ignores the size, rosbags rejects the bag (an ``AssertionError`` inside
``rosbags.rosbag1.Reader.open``). ``../shared/data/rosbag/laser_scan_matcher_demo.bag`` is such a bag:
its first index-data record says 5,560 bytes for 278 entries (3,336 bytes). rosbags has no unindexed
mode, no reindexing and no tolerant option, and ``rosbags-convert`` uses the same reader, so there is no
rosbags fallback: such a bag raises :class:`~coopslam.errors.InputError` explaining this. The remedy is to
rewrite the bag with ROS 1's ``rosbag`` (e.g. ``rosbag filter old.bag new.bag "True"`` in a ROS Noetic
environment), which writes fresh index records. ``rosbag reindex`` rebuilds only the index section at the
end of the file and leaves the per-chunk records in place, so it is not expected to help.
"""

from __future__ import annotations

import logging
import math
from array import array
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, InputError
from ..rotation import quat_to_matrix, quaternion_to_yaw
from ..se2 import compose, relative, wrap_angle
from ..types import ReadStats, Scan
from .options import DatasetOptions
from .cloud import (
    LIVOX_MSGTYPES,
    CloudProjection,
    decode_livox,
    decode_livox_raw,
    decode_pointcloud2,
    project_cloud,
    register_livox_types,
)
from .tf import TfBuffer, TfError, Transform

__all__ = [
    "RosbagDataset",
    "BagSummary",
    "TopicSummary",
    "BagPlan",
    "read_summary",
    "SCAN_TYPES",
    "ODOMETRY_TYPE",
    "TF_TYPES",
    "ODOM_HOLD",
    "DEFAULT_LASER_MAX_RANGE",
]

log = logging.getLogger("coopslam.datasets")

SCAN_TYPES = {
    "sensor_msgs/msg/LaserScan": "laserscan",
    "sensor_msgs/msg/PointCloud2": "pointcloud2",
    **{t: "livox" for t in LIVOX_MSGTYPES},
}
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
TF_TOPICS = ("/tf", "/tf_static")
ODOM_HOLD = 0.2  # s: odometry held constant this far beyond its first/last message
TF_TOLERANCE = 0.5  # s: a dynamic TF link held this far beyond its history
DEFAULT_LASER_MAX_RANGE = 80.0
TILT_NOTE_DEG = 2.0
BASE_FRAME_NAMES = ("base_footprint", "base_link")
FLOOR_FRAME = "base_footprint"


# -- opening bags -------------------------------------------------------------------------------------


def _default_typestore():
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    register_livox_types(ts)
    return ts


def _cannot_open(path: Path, err: BaseException) -> InputError:
    if isinstance(err, AssertionError):
        return InputError(
            str(path),
            "rosbags cannot read this bag: its ROS 1 reader rejected the bag's index records (a consistency "
            "check failed; ROS C Turtle's rosbag, before 1.1.15, wrote index-data records with a wrong size, "
            "which ROS's own rosbag tolerates and rosbags does not). rosbags has no unindexed or reindexing "
            "mode to fall back on. Rewrite the bag with ROS 1's rosbag, which writes fresh index records "
            '(e.g. `rosbag filter in.bag out.bag "True"`), and read the new file.',
        )
    text = " ".join(str(a) for a in err.args) or type(err).__name__
    return InputError(str(path), f"rosbags cannot read this bag: {text}")


@contextmanager
def _open_reader(path: Path):
    """An open ``AnyReader`` on ``path`` with the Livox types registered; errors become InputError."""
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([path], default_typestore=_default_typestore())
        reader.open()
    except FileNotFoundError as err:
        if path.is_dir():
            raise InputError(str(path), "not a ROS 2 bag folder (no metadata.yaml)") from err
        raise InputError(str(path), f"not a bag: {err}") from err
    except Exception as err:  # rosbags raises AnyReaderError, ReaderError, AssertionError, ...
        raise _cannot_open(path, err) from err
    try:
        if any(c.msgtype in LIVOX_MSGTYPES for c in reader.connections):
            try:
                register_livox_types(reader.typestore)
            except Exception as err:
                raise InputError(str(path), f"cannot register the Livox message types: {err}") from err
        yield reader
    finally:
        try:
            reader.close()
        except Exception:  # closing after a failure must not hide it
            pass


def _messages(path: Path, reader, connections) -> Iterator[tuple[object, int, bytes]]:
    """``reader.messages(connections)`` with rosbags' errors turned into InputError."""
    if not connections:
        return
    it = reader.messages(connections=connections)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except Exception as err:
            raise InputError(str(path), f"cannot read messages: {err}") from err
        yield item


def _deserialize(path: Path, reader, raw, conn, where: str):
    try:
        return reader.deserialize(raw, conn.msgtype)
    except Exception as err:
        raise InputError(str(path), f"{where}: cannot decode {conn.msgtype}: {err}") from err


# -- summary ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds: topics with types and message counts, and its time span (seconds)."""

    path: Path
    storage: str
    start: float
    end: float
    message_count: int
    topics: tuple[TopicSummary, ...]

    @property
    def duration(self) -> float:
        return max(0.0, self.end - self.start)

    def of_type(self, *msgtypes: str, with_messages: bool = True) -> list[TopicSummary]:
        return [t for t in self.topics if t.msgtype in msgtypes and (t.count > 0 or not with_messages)]

    def topic(self, name: str) -> TopicSummary | None:
        return next((t for t in self.topics if t.name == name), None)


def _storage_name(path: Path) -> str:
    if path.suffix == ".bag":
        return "ROS 1 bag"
    mcap = any(path.glob("*.mcap")) if path.is_dir() else path.suffix == ".mcap"
    return "ROS 2 bag (mcap)" if mcap else "ROS 2 bag (sqlite3)"


def read_summary(path: str | Path) -> BagSummary:
    """Topics, types, counts and time span of a bag; InputError when rosbags cannot open it."""
    path = Path(path)
    if not path.exists():
        raise InputError(str(path), "no such file or directory")
    with _open_reader(path) as reader:
        topics = tuple(
            TopicSummary(name, info.msgtype or "(mixed types)", int(info.msgcount))
            for name, info in sorted(reader.topics.items())
        )
        count = int(reader.message_count)
        if count:
            start, end = reader.start_time * 1e-9, reader.end_time * 1e-9
        else:
            start = end = 0.0
    return BagSummary(path, _storage_name(path), start, end, count, topics)


# -- choices ------------------------------------------------------------------------------------------


def _topic_list(topics) -> str:
    return ", ".join(f"{t.name} ({t.msgtype}, {t.count} msgs)" for t in topics) or "none"


def choose_scan_topic(summary: BagSummary, options: DatasetOptions) -> TopicSummary:
    """The scan topic: ``options.scan_topic`` or the only scan-like topic; InputError otherwise."""
    src = str(summary.path)
    candidates = summary.of_type(*SCAN_TYPES)
    if options.scan_topic is not None:
        want = options.scan_topic if options.scan_topic.startswith("/") else "/" + options.scan_topic
        t = summary.topic(want) or summary.topic(options.scan_topic)
        if t is None:
            raise InputError(
                src, f"scan topic {options.scan_topic!r} is not in the bag; scan topics: {_topic_list(candidates)}"
            )
        if t.msgtype not in SCAN_TYPES:
            raise InputError(
                src,
                f"topic {t.name} is {t.msgtype}, not a scan (LaserScan, PointCloud2 or Livox CustomMsg); "
                f"scan topics: {_topic_list(candidates)}",
            )
        if t.count == 0:
            raise InputError(src, f"scan topic {t.name} has no messages")
        return t
    if not candidates:
        listed = _topic_list(summary.topics)
        raise InputError(src, f"no LaserScan, PointCloud2 or Livox CustomMsg topic with messages; topics: {listed}")
    if len(candidates) > 1:
        raise InputError(src, f"several scan topics, choose one with --scan-topic: {_topic_list(candidates)}")
    return candidates[0]


def choose_odometry_topic(summary: BagSummary, options: DatasetOptions) -> str | None:
    """The odometry topic name, ``"tf"``, or ``"none"`` (``None``: decide after reading TF)."""
    src = str(summary.path)
    candidates = summary.of_type(ODOMETRY_TYPE)
    want = options.odom_topic
    if want is not None:
        if want.lower() in ("tf", "none"):
            return want.lower()
        t = summary.topic(want if want.startswith("/") else "/" + want) or summary.topic(want)
        if t is None:
            raise InputError(
                src, f"odometry topic {want!r} is not in the bag; odometry topics: {_topic_list(candidates)}"
            )
        if t.msgtype != ODOMETRY_TYPE:
            raise InputError(
                src, f"topic {t.name} is {t.msgtype}, not nav_msgs/Odometry; odometry topics: {_topic_list(candidates)}"
            )
        return t.name
    if len(candidates) > 1:
        raise InputError(
            src, f"several odometry topics, choose one with --odom-topic (or 'tf', 'none'): {_topic_list(candidates)}"
        )
    return candidates[0].name if candidates else None


# -- odometry track -----------------------------------------------------------------------------------


class _OdomTrack:
    """Poses in the odom frame at increasing stamps, heading unwrapped for interpolation; ``offset``
    (the base frame's planar pose in the tracked frame) is composed after interpolating."""

    def __init__(self, stamps: np.ndarray, poses: np.ndarray, offset: np.ndarray | None = None) -> None:
        self.stamps = np.asarray(stamps, dtype=np.float64)
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3).copy()
        if len(p):
            p[:, 2] = np.unwrap(p[:, 2])
        self.poses = p
        self.offset = None if offset is None or not np.any(offset) else np.asarray(offset, dtype=np.float64)

    def __len__(self) -> int:
        return int(self.stamps.size)

    def covers(self, t: float) -> bool:
        return bool(self.stamps.size) and self.stamps[0] - ODOM_HOLD <= t <= self.stamps[-1] + ODOM_HOLD

    def at(self, t) -> np.ndarray:
        """Pose(s) at ``t`` (scalar or (k,)), held constant outside the span; heading wrapped."""
        t = np.asarray(t, dtype=np.float64)
        out = np.stack([np.interp(t, self.stamps, self.poses[:, i]) for i in range(3)], axis=-1)
        out[..., 2] = wrap_angle(out[..., 2])
        return out if self.offset is None else compose(out, self.offset)

    def motion(self, stamp: float, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Base poses at times in [t0, t1] (relative to ``stamp``) in the base frame at ``stamp``."""
        a, b = stamp + t0, stamp + t1
        inner = self.stamps[(self.stamps > a) & (self.stamps < b)]
        ts = np.concatenate(([a], inner, [b, stamp]))
        ts = np.unique(ts)
        ref = self.at(stamp)
        return ts - stamp, relative(ref, self.at(ts))


# -- the plan: what pass 1 found ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BagPlan:
    """How a bag will be read: the topics and frames chosen, and why."""

    scan_topic: str
    scan_type: str
    scan_kind: str
    scan_frame: str
    base_frame: str
    odometry: str  # "topic /odom", "tf odom -> base_link" or "none"
    odom_frame: str | None
    floor_frame: str | None
    laser_offset: np.ndarray | None
    notes: tuple[str, ...] = ()

    def describe(self) -> list[str]:
        out = [
            f"scan topic: {self.scan_topic} ({self.scan_type}), frame {self.scan_frame or '(empty)'}",
            f"base frame: {self.base_frame}",
            f"odometry: {self.odometry}",
        ]
        if self.laser_offset is not None:
            x, y, t = self.laser_offset
            out.append(f"laser mount in base: x {x:.3f} m, y {y:.3f} m, yaw {math.degrees(t):.2f} deg")
        return out + [f"note: {n}" for n in self.notes]


@dataclass
class _Motion:
    """Pass-1 results: TF, the odometry track and what was learned about frames."""

    tf: TfBuffer
    odom_stamps: np.ndarray
    odom_poses: np.ndarray
    odom_frame: str | None
    odom_child: str | None
    odom_messages: int
    odom_rejected: int
    scan_frame: str
    notes: list[str] = field(default_factory=list)


def _stamp(header, bag_ns: int) -> float:
    s = header.stamp
    if s.sec == 0 and s.nanosec == 0:
        return bag_ns * 1e-9
    return s.sec + 1e-9 * s.nanosec


def _norm(frame: str) -> str:
    return frame[1:] if frame.startswith("/") else frame


class RosbagDataset:
    """A ROS 1 or ROS 2 bag as a :class:`~coopslam.datasets.base.Dataset`: iterate to stream its scans.

    Construction opens the bag once and chooses the scan and odometry topics (InputError when it cannot);
    :meth:`plan` reads TF and odometry (pass 1, cached) and says which frames will be used.
    ``stats`` (:class:`~coopslam.types.ReadStats`) is refilled on each iteration.
    """

    def __init__(self, path: str | Path, options: DatasetOptions | None = None) -> None:
        self.path = Path(path)
        self.options = options or DatasetOptions()
        mr = self.options.max_range
        if mr is not None and not (isinstance(mr, (int, float)) and math.isfinite(mr) and mr > 0):
            raise ConfigError(f"max_range must be a positive number of metres, got {mr!r}")
        self.summary = read_summary(self.path)
        self.name = self.path.stem if self.path.is_file() else self.path.name
        self.stats = ReadStats()
        self.scan = choose_scan_topic(self.summary, self.options)
        self.scan_kind = SCAN_TYPES[self.scan.msgtype]
        self._odom_choice = choose_odometry_topic(self.summary, self.options)
        self.projection = CloudProjection.from_options(self.options) if self.scan_kind != "laserscan" else None
        self._motion: _Motion | None = None
        self._plan: BagPlan | None = None
        self._track: _OdomTrack | None = None

    def __repr__(self) -> str:
        return f"RosbagDataset({str(self.path)!r}, scan_topic={self.scan.name!r})"

    # -- pass 1 -----------------------------------------------------------------------------------

    def _read_motion(self) -> _Motion:
        src = self.path
        tf = TfBuffer(tolerance=TF_TOLERANCE)
        odom = array("d")
        odom_frame = odom_child = None
        n_odom = rejected = 0
        scan_frame = ""
        odom_topic = self._odom_choice if self._odom_choice not in (None, "tf", "none") else None
        with _open_reader(src) as reader:
            conns = reader.connections
            scan_conns = [c for c in conns if c.topic == self.scan.name]
            for conn, bag_ns, raw in _messages(src, reader, scan_conns):
                scan_frame = self._scan_header(reader, conn, raw, bag_ns)[1]
                break
            tf_conns = [c for c in conns if c.topic in TF_TOPICS and c.msgtype in TF_TYPES]
            odom_conns = [c for c in conns if odom_topic is not None and c.topic == odom_topic]
            for conn, bag_ns, raw in _messages(src, reader, tf_conns + odom_conns):
                msg = _deserialize(src, reader, raw, conn, conn.topic)
                if conn.topic in TF_TOPICS:
                    static = conn.topic == "/tf_static"
                    for ts in msg.transforms:
                        tr, q = ts.transform.translation, ts.transform.rotation
                        parent, child = ts.header.frame_id, ts.child_frame_id
                        try:
                            if static:
                                tf.set_static(
                                    parent, child, Transform.from_quat((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
                                )
                            else:
                                quat_to_matrix((q.x, q.y, q.z, q.w))  # rejects zero quaternions
                                tf.add_dynamic(
                                    parent, child, _stamp(ts.header, bag_ns), (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)
                                )
                        except ValueError:
                            tf.conflicts += 1
                    continue
                n_odom += 1
                t = _stamp(msg.header, bag_ns)
                p = msg.pose.pose
                if odom and t <= odom[-7]:
                    rejected += 1
                    continue
                if not all(math.isfinite(v) for v in (p.position.x, p.position.y, p.orientation.z, p.orientation.w)):
                    rejected += 1
                    continue
                q = p.orientation
                odom.extend((t, p.position.x, p.position.y, q.x, q.y, q.z, q.w))
                if odom_frame is None:
                    odom_frame, odom_child = _norm(msg.header.frame_id), _norm(msg.child_frame_id)
        arr = np.frombuffer(odom, dtype=np.float64).reshape(-1, 7) if odom else np.zeros((0, 7))
        poses = np.column_stack((arr[:, 1:3], quaternion_to_yaw(arr[:, 3:7])))
        notes = []
        if tf.conflicts:
            notes.append(
                f"{tf.conflicts} TF transforms ignored (a second parent for a frame, a loop, or a bad quaternion)"
            )
        if rejected:
            notes.append(f"{rejected} odometry messages ignored (stamp not after the previous one, or not finite)")
        return _Motion(
            tf, arr[:, 0].copy(), poses, odom_frame, odom_child, n_odom, rejected, _norm(scan_frame), notes
        )

    def _scan_header(self, reader, conn, raw, bag_ns) -> tuple[float, str]:
        if conn.msgtype in LIVOX_MSGTYPES:
            fast = decode_livox_raw(raw, cdr=reader.is2)
            if fast is not None:
                return (fast[0] * 1e-9 if fast[0] else bag_ns * 1e-9), fast[1]
        msg = _deserialize(self.path, reader, raw, conn, conn.topic)
        return _stamp(msg.header, bag_ns), msg.header.frame_id

    def _choose_base(self, m: _Motion) -> tuple[str, list[str]]:
        src = str(self.path)
        tf = m.tf
        frames = tf.frames
        notes: list[str] = []
        want = self.options.base_frame
        if want is not None:
            want = _norm(want)
            if want not in frames and want not in (m.odom_child, m.scan_frame):
                known = sorted(frames | {f for f in (m.odom_child, m.scan_frame) if f})
                raise InputError(
                    src, f"base frame {want!r} is not in the bag's TF; frames: {', '.join(known) or 'none'}"
                )
            return want, notes
        if self._odom_choice not in ("none", "tf") and m.odom_child:
            return m.odom_child, notes
        odom_frames = [f for f in sorted(frames) if f == "odom" or f.startswith("odom")]
        for of in odom_frames:
            kids = tf.dynamic_children(of)
            if len(kids) == 1:
                return kids[0], notes
            if len(kids) > 1:
                raise InputError(
                    src, f"frame {of!r} has several children in /tf ({', '.join(kids)}); choose one with --base-frame"
                )
        named = [f for f in BASE_FRAME_NAMES if f in frames]
        if len(named) == 2:
            # REP-120: base_footprint is base_link's projection on the floor; the one nearer the TF root is
            # the one odometry moves.
            fp, bl = named
            return (fp if fp in self._ancestors(tf, bl) else bl), notes
        if named:
            return named[0], notes
        if m.scan_frame and m.scan_frame in frames:
            chain = self._ancestors(tf, m.scan_frame)
            if all(tf.is_static(f) for f in chain[:-1]):
                notes.append(
                    f"no base_link/base_footprint in TF: {chain[-1]!r}, "
                    "the root of the laser's rigid TF tree, is the base"
                )
                return chain[-1], notes
            known = ", ".join(sorted(frames))
            raise InputError(
                src, f"no base_link/base_footprint in TF and no odometry; choose --base-frame among: {known}"
            )
        notes.append("no base frame in TF: scans are taken in the laser frame (laser offset identity)")
        return m.scan_frame or "laser", notes

    @staticmethod
    def _ancestors(tf: TfBuffer, frame: str) -> list[str]:
        out = [frame]
        while (p := tf.parent(out[-1])) is not None and p not in out:
            out.append(p)
        return out

    def _resolve(self) -> tuple[BagPlan, _OdomTrack | None]:
        m = self._motion
        assert m is not None
        src = str(self.path)
        tf = m.tf
        notes = list(m.notes)
        base, more = self._choose_base(m)
        notes += more
        track: _OdomTrack | None = None
        odom_desc, odom_frame = "none", None
        choice = self._odom_choice
        if choice not in ("tf", "none") and choice is not None:
            if len(m.odom_stamps) == 0:
                notes.append(f"odometry topic {choice} has no usable messages")
            else:
                child = m.odom_child or base
                offset = None
                if child != base:
                    if tf.can_transform(child, base):
                        offset = tf.lookup(child, base, None).planar()
                    else:
                        notes.append(
                            f"odometry is of frame {child!r}, not connected to base {base!r} in TF: used as is"
                        )
                track = _OdomTrack(m.odom_stamps, m.odom_poses, offset)
                odom_desc, odom_frame = f"topic {choice} ({m.odom_frame} -> {child})", m.odom_frame
        elif choice != "none":
            odom_frame = next((f for f in self._ancestors(tf, base)[1:] if f == "odom" or f.startswith("odom")), None)
            if odom_frame is not None:
                track = self._track_from_tf(tf, odom_frame, base)
                if track is not None:
                    odom_desc = f"tf {odom_frame} -> {base}"
            if track is None:
                if choice == "tf":
                    raise InputError(src, f"--odom-topic tf: no dynamic odom -> {base} transform in /tf")
                odom_frame = None
        if track is None:
            notes.append("no odometry in the bag: Scan.odom is None (use laser odometry)")
        scan_frame = m.scan_frame
        laser_offset = None
        floor = None
        if self.scan_kind == "laserscan":
            if scan_frame and tf.can_transform(base, scan_frame):
                t = tf.lookup(base, scan_frame, None)
                laser_offset = t.planar()
                tilt = math.degrees(t.tilt())
                if TILT_NOTE_DEG < tilt < 180.0 - TILT_NOTE_DEG:
                    notes.append(f"laser tilted {tilt:.1f} deg from the base plane: beams projected as if level")
                elif tilt >= 180.0 - TILT_NOTE_DEG:
                    notes.append("laser mounted upside down: beams reversed")
            elif scan_frame != base:
                notes.append(f"laser frame {scan_frame!r} not connected to {base!r} in TF: laser at the base origin")
        else:
            if not (scan_frame and tf.can_transform(base, scan_frame)) and scan_frame != base:
                notes.append(
                    f"cloud frame {scan_frame!r} not connected to {base!r} in TF: lidar taken at the base origin, level"
                )
            if base != FLOOR_FRAME and tf.can_transform(FLOOR_FRAME, base):
                floor = FLOOR_FRAME
            elif base != FLOOR_FRAME:
                notes.append(f"no {FLOOR_FRAME} in TF: the floor is taken as z = 0 of {base!r}")
            else:
                floor = FLOOR_FRAME
        plan = BagPlan(
            scan_topic=self.scan.name,
            scan_type=self.scan.msgtype,
            scan_kind=self.scan_kind,
            scan_frame=scan_frame,
            base_frame=base,
            odometry=odom_desc,
            odom_frame=odom_frame,
            floor_frame=floor,
            laser_offset=laser_offset,
            notes=tuple(notes),
        )
        return plan, track

    @staticmethod
    def _track_from_tf(tf: TfBuffer, odom_frame: str, base: str) -> _OdomTrack | None:
        chain = []
        f = base
        while f != odom_frame:
            chain.append(f)
            f = tf.parent(f)
            if f is None:
                return None
        spans = [tf.history(c)[:, 0] for c in chain if not tf.is_static(c)]
        spans = [s for s in spans if s.size]
        if not spans:
            return None
        lo, hi = max(s[0] for s in spans), min(s[-1] for s in spans)
        stamps = np.unique(np.concatenate(spans))
        stamps = stamps[(stamps >= lo) & (stamps <= hi)]
        if stamps.size == 0:
            return None
        poses = np.array([tf.lookup(odom_frame, base, float(t)).planar() for t in stamps])
        return _OdomTrack(stamps, poses)

    def plan(self) -> BagPlan:
        """Read TF and odometry (once) and return how the bag will be read."""
        if self._plan is None:
            self._motion = self._read_motion()
            self._plan, self._track = self._resolve()
        return self._plan

    # -- pass 2 -----------------------------------------------------------------------------------

    def __iter__(self) -> Iterator[Scan]:
        plan = self.plan()
        assert self._motion is not None
        self.stats = stats = ReadStats()
        if self._track is not None:
            topic = plan.odometry.startswith("topic")
            stats.odometry_messages = self._motion.odom_messages if topic else len(self._track)
        stats.notes.extend(plan.notes)
        state = _IterState()
        try:
            with _open_reader(self.path) as reader:
                conns = [c for c in reader.connections if c.topic == self.scan.name]
                for k, (conn, bag_ns, raw) in enumerate(_messages(self.path, reader, conns)):
                    stats.lines += 1
                    scan = self._scan(reader, conn, bag_ns, raw, k, plan, state)
                    if scan is None:
                        continue
                    if state.last_stamp is not None and scan.stamp <= state.last_stamp:
                        if scan.stamp == state.last_stamp:
                            stats.skipped_duplicate_stamps += 1
                        else:
                            stats.skipped_backwards_stamps += 1
                        continue
                    state.last_stamp = scan.stamp
                    stats.scans += 1
                    yield scan
        finally:
            self._report(state)
        if stats.scans == 0:
            raise InputError(
                str(self.path),
                f"no usable scans on {self.scan.name}" + (f" ({'; '.join(stats.notes)})" if stats.notes else ""),
            )

    def _report(self, state: _IterState) -> None:
        stats = self.stats
        if state.no_odom:
            stats.notes.append(f"{state.no_odom} scans outside the odometry's time span skipped")
        if state.empty:
            stats.notes.append(f"{state.empty} empty scans or clouds skipped")
        if state.dropped_points:
            stats.notes.append(f"{state.dropped_points} cloud points with non-finite coordinates dropped")
        if state.tf_missing:
            stats.notes.append(f"{state.tf_missing} scans without a sensor transform at their stamp skipped")
        if state.deskew_note:
            stats.notes.append(state.deskew_note)
        skipped = stats.skipped_backwards_stamps + stats.skipped_duplicate_stamps
        if skipped and not state.reported:
            state.reported = True
            log.warning(
                "%s: %d scans skipped whose stamp did not increase (%d backwards, %d duplicate)",
                self.path.name,
                skipped,
                stats.skipped_backwards_stamps,
                stats.skipped_duplicate_stamps,
            )

    def _sensor_pose(self, plan: BagPlan, stamp: float, state: _IterState) -> Transform | None:
        """Pose of the scan's frame in the base frame at ``stamp`` (cached when the chain is static)."""
        if state.static_mount is not None:
            return state.static_mount
        tf = self._motion.tf  # type: ignore[union-attr]
        frame = plan.scan_frame
        if not frame or not tf.can_transform(plan.base_frame, frame):
            state.static_mount = Transform.identity()
            return state.static_mount
        chain = self._ancestors(tf, frame)
        base_chain = self._ancestors(tf, plan.base_frame)
        if all(tf.is_static(f) for f in chain if f not in base_chain) and all(
            tf.is_static(f) for f in base_chain if f not in chain
        ):
            state.static_mount = tf.lookup(plan.base_frame, frame, None)
            return state.static_mount
        try:
            return tf.lookup(plan.base_frame, frame, stamp)
        except TfError:
            return None

    def _scan(self, reader, conn, bag_ns, raw, k, plan: BagPlan, state: _IterState) -> Scan | None:
        source = f"{self.path.name}:{conn.topic}#{k}"
        if self.scan_kind == "livox":
            fast = decode_livox_raw(raw, cdr=reader.is2)
            if fast is not None:
                stamp_ns, _frame, pts = fast
                stamp = stamp_ns * 1e-9 if stamp_ns else bag_ns * 1e-9
            else:
                msg = _deserialize(self.path, reader, raw, conn, source)
                stamp, pts = _stamp(msg.header, bag_ns), decode_livox(msg)
            return self._cloud_scan(stamp, pts, plan, state, source)
        msg = _deserialize(self.path, reader, raw, conn, source)
        stamp = _stamp(msg.header, bag_ns)
        if self.scan_kind == "pointcloud2":
            try:
                pts = decode_pointcloud2(msg, stamp)
            except ValueError as err:
                raise InputError(str(self.path), f"{source}: {err}") from err
            return self._cloud_scan(stamp, pts, plan, state, source)
        return self._laser_scan(msg, stamp, plan, state, source)

    def _odom_at(self, stamp: float, state: _IterState) -> tuple[bool, np.ndarray | None]:
        if self._track is None:
            return True, None
        if not self._track.covers(stamp):
            state.no_odom += 1
            return False, None
        return True, self._track.at(stamp)

    def _laser_scan(self, msg, stamp: float, plan: BagPlan, state: _IterState, source: str) -> Scan | None:
        stats = self.stats
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        n = ranges.size
        if n == 0:
            state.empty += 1
            return None
        amin, inc = float(msg.angle_min), float(msg.angle_increment)
        if not (math.isfinite(amin) and math.isfinite(inc) and inc != 0.0):
            raise InputError(str(self.path), f"{source}: bad beam angles (angle_min {amin}, increment {inc})")
        rmin = float(msg.range_min) if math.isfinite(msg.range_min) and msg.range_min > 0 else 0.0
        rmax = (
            float(msg.range_max) if math.isfinite(msg.range_max) and msg.range_max > rmin else DEFAULT_LASER_MAX_RANGE
        )
        if self.options.max_range is not None:
            rmax = min(rmax, float(self.options.max_range))
        ok, odom = self._odom_at(stamp, state)
        if not ok:
            return None
        mount = self._sensor_pose(plan, stamp, state)
        if mount is None:
            state.tf_missing += 1
            return None
        if inc < 0:  # clockwise scanner: store counter-clockwise
            ranges, amin, inc = ranges[::-1].copy(), amin + (n - 1) * inc, -inc
        if mount.rotation[2, 2] < 0.0:  # upside down: bearings mirror about the laser's x axis
            ranges, amin = ranges[::-1].copy(), -(amin + (n - 1) * inc)
        with np.errstate(invalid="ignore"):
            far = ranges >= rmax  # +inf included
            bad = np.isnan(ranges) | (ranges <= rmin)  # -inf, zero and negative included
        stats.invalid_beams += int(np.count_nonzero(bad))
        stats.max_range_beams += int(np.count_nonzero(far))
        return Scan(
            stamp=stamp,
            ranges=ranges,
            angle_min=amin,
            angle_increment=inc,
            range_min=rmin,
            range_max=rmax,
            odom=odom,
            laser_offset=mount.planar(),
            source=source,
        )

    def _cloud_scan(self, stamp: float, pts, plan: BagPlan, state: _IterState, source: str) -> Scan | None:
        proj = self.projection
        assert proj is not None
        state.dropped_points += pts.dropped
        if len(pts) == 0:
            state.empty += 1
            return None
        ok, odom = self._odom_at(stamp, state)
        if not ok:
            return None
        mount = self._sensor_pose(plan, stamp, state)
        if mount is None:
            state.tf_missing += 1
            return None
        if state.floor_height is None:
            tf = self._motion.tf  # type: ignore[union-attr]
            state.floor_height = (
                float(tf.lookup(plan.floor_frame, plan.base_frame, None).translation[2])
                if plan.floor_frame and plan.floor_frame != plan.base_frame
                else 0.0
            )
        motion = None
        if self.options.deskew:
            if pts.times is None:
                state.deskew_note = "de-skew asked for, but the clouds have no per-point time field"
            elif self._track is None:
                state.deskew_note = "de-skew asked for, but the bag has no odometry"
            elif pts.times.size:
                motion = self._track.motion(stamp, float(pts.times.min()), float(pts.times.max()))
        ranges = project_cloud(pts.xyz, pts.times, mount, proj, motion=motion, floor_height=state.floor_height)
        return Scan(
            stamp=stamp,
            ranges=ranges,
            angle_min=proj.angle_min,
            angle_increment=proj.angle_increment,
            range_min=proj.range_min,
            range_max=proj.range_max,
            odom=odom,
            laser_offset=np.zeros(3),
            source=source,
        )


@dataclass
class _IterState:
    last_stamp: float | None = None
    no_odom: int = 0
    empty: int = 0
    dropped_points: int = 0
    tf_missing: int = 0
    deskew_note: str = ""
    static_mount: Transform | None = None
    floor_height: float | None = None
    reported: bool = False
