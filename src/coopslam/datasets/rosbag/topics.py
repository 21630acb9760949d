"""What to read from a ROS bag: what it holds (topics, types, counts), which scan and odometry topics
to use, and which frames, following REP-105 (``map → odom → base_link``/``base_footprint`` ``→`` sensor).

* **Topics**: the scan topic (``sensor_msgs/LaserScan``, ``sensor_msgs/PointCloud2`` or Livox
  ``livox_ros_driver2/CustomMsg``), odometry topic and base frame are found automatically when there is
  one candidate; otherwise ``options.scan_topic`` / ``odom_topic`` / ``base_frame`` decide, and an
  ambiguous or unknown choice raises :class:`~coopslam.errors.InputError` listing the candidates.
  ``odom_topic`` may also be ``"tf"`` (odometry from ``odom → base`` in TF) or ``"none"``.
* **Base frame**: the odometry's ``child_frame_id``, else the child of ``odom`` in ``/tf``, else
  ``base_footprint`` or ``base_link`` (the one nearer the TF root), else the root of the laser's rigid
  (all-static) TF tree; with no TF at all the scans stay in the laser frame (noted).
* **Odometry**: ``nav_msgs/Odometry`` messages (their ``child_frame_id`` moved to the base frame through
  TF if it differs), or, when the bag has no odometry topic, the ``odom → base`` transform in ``/tf``,
  as an :class:`OdomTrack`. No odometry at all is noted (the pipeline then falls back to laser odometry).
* **Laser mount**: the scan frame's pose in the base frame from TF (``/tf_static`` and ``/tf``, chains of
  any length), with a note for a laser tilted by more than :data:`TILT_NOTE_DEG` or upside down.

:func:`plan_reading` turns what the bag's first pass read (:class:`BagMotion`) into a :class:`BagPlan`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...se2 import compose, relative, wrap_angle
from ..cloud import LIVOX_MSGTYPES
from ..options import DatasetOptions
from ..tf import TfBuffer, normalize_frame
from .reader import open_reader

__all__ = [
    "TopicSummary",
    "BagSummary",
    "read_summary",
    "choose_scan_topic",
    "choose_odometry_topic",
    "choose_base_frame",
    "OdomTrack",
    "BagMotion",
    "BagPlan",
    "plan_reading",
    "ancestors",
    "SCAN_TYPES",
    "ODOMETRY_TYPE",
    "TF_TYPES",
    "TF_TOPICS",
    "ODOM_HOLD",
]

SCAN_TYPES = {
    "sensor_msgs/msg/LaserScan": "laserscan",
    "sensor_msgs/msg/PointCloud2": "pointcloud2",
    **{t: "livox" for t in LIVOX_MSGTYPES},
}
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
TF_TOPICS = ("/tf", "/tf_static")
ODOM_HOLD = 0.2  # s: odometry held constant this far beyond its first/last message
TILT_NOTE_DEG = 2.0
BASE_FRAME_NAMES = ("base_footprint", "base_link")
FLOOR_FRAME = "base_footprint"


# -- what the bag holds -------------------------------------------------------------------------------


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
    with open_reader(path) as reader:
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


# -- topics -------------------------------------------------------------------------------------------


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


# -- frames and odometry ------------------------------------------------------------------------------


class OdomTrack:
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


@dataclass
class BagMotion:
    """What the first pass over a bag read: TF, the odometry messages (stamps, planar poses) and the
    frames they name."""

    tf: TfBuffer
    odom_stamps: np.ndarray
    odom_poses: np.ndarray
    odom_frame: str | None
    odom_child: str | None
    odom_messages: int
    odom_rejected: int
    scan_frame: str
    notes: list[str] = field(default_factory=list)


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


def choose_base_frame(m: BagMotion, options: DatasetOptions, odom_choice: str | None, src: str
                      ) -> tuple[str, list[str]]:
    """The robot's base frame (see the module) and the notes on how it was found."""
    tf = m.tf
    frames = tf.frames
    notes: list[str] = []
    want = options.base_frame
    if want is not None:
        want = normalize_frame(want)
        if want not in frames and want not in (m.odom_child, m.scan_frame):
            known = sorted(frames | {f for f in (m.odom_child, m.scan_frame) if f})
            raise InputError(
                src, f"base frame {want!r} is not in the bag's TF; frames: {', '.join(known) or 'none'}"
            )
        return want, notes
    if odom_choice not in ("none", "tf") and m.odom_child:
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
        return (fp if fp in ancestors(tf, bl) else bl), notes
    if named:
        return named[0], notes
    if m.scan_frame and m.scan_frame in frames:
        chain = ancestors(tf, m.scan_frame)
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


def ancestors(tf: TfBuffer, frame: str) -> list[str]:
    """``frame`` and its parents up to the root of its TF tree."""
    out = [frame]
    while (p := tf.parent(out[-1])) is not None and p not in out:
        out.append(p)
    return out


def plan_reading(m: BagMotion, scan: TopicSummary, options: DatasetOptions, odom_choice: str | None, src: str
                 ) -> tuple[BagPlan, OdomTrack | None]:
    """How to read the bag, from what its first pass found: the base frame, the odometry source (as a
    track of poses, None without odometry), the laser mount and the floor frame."""
    scan_kind = SCAN_TYPES[scan.msgtype]
    tf = m.tf
    notes = list(m.notes)
    base, more = choose_base_frame(m, options, odom_choice, src)
    notes += more
    track: OdomTrack | None = None
    odom_desc, odom_frame = "none", None
    if odom_choice not in ("tf", "none") and odom_choice is not None:
        if len(m.odom_stamps) == 0:
            notes.append(f"odometry topic {odom_choice} has no usable messages")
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
            track = OdomTrack(m.odom_stamps, m.odom_poses, offset)
            odom_desc, odom_frame = f"topic {odom_choice} ({m.odom_frame} -> {child})", m.odom_frame
    elif odom_choice != "none":
        odom_frame = next((f for f in ancestors(tf, base)[1:] if f == "odom" or f.startswith("odom")), None)
        if odom_frame is not None:
            track = _track_from_tf(tf, odom_frame, base)
            if track is not None:
                odom_desc = f"tf {odom_frame} -> {base}"
        if track is None:
            if odom_choice == "tf":
                raise InputError(src, f"--odom-topic tf: no dynamic odom -> {base} transform in /tf")
            odom_frame = None
    if track is None:
        notes.append("no odometry in the bag: Scan.odom is None (use laser odometry)")
    scan_frame = m.scan_frame
    laser_offset = None
    floor = None
    if scan_kind == "laserscan":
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
        scan_topic=scan.name,
        scan_type=scan.msgtype,
        scan_kind=scan_kind,
        scan_frame=scan_frame,
        base_frame=base,
        odometry=odom_desc,
        odom_frame=odom_frame,
        floor_frame=floor,
        laser_offset=laser_offset,
        notes=tuple(notes),
    )
    return plan, track


def _track_from_tf(tf: TfBuffer, odom_frame: str, base: str) -> OdomTrack | None:
    """The odom -> base poses at every stamp of the dynamic links between them, where all of them have data."""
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
    return OdomTrack(stamps, poses)
