"""ROS bags as a :class:`~coopslam.datasets.base.Dataset`: the bag's messages converted to
:class:`~coopslam.types.Scan` (topics and frames chosen by :mod:`.topics`, the bag opened by :mod:`.reader`).

* **Scan stamp**: the message header stamp (the bag's receive time only when the header stamp is 0).
* **Laser mount** (``Scan.laser_offset``): the planar pose ``(x, y, yaw)`` of the scan's frame in the
  base frame. An upside-down laser (its z axis pointing down) has its beams reversed so the scan stays
  counter-clockwise; a tilted laser is projected as if level. Clouds (``sensor_msgs/PointCloud2``, Livox
  ``CustomMsg``) are projected to a planar scan in the base frame with the full 3D extrinsics
  (:mod:`coopslam.datasets.cloud`), so their ``laser_offset`` is the identity.
* **Odometry** (``Scan.odom``): the odom pose of the base frame at the scan stamp, interpolated (linear in
  x, y and heading) along the chosen odometry. Scans more than :data:`~.topics.ODOM_HOLD` seconds outside
  the odometry's time span are skipped (noted). No odometry at all: ``Scan.odom`` is None and
  ``stats.notes`` says so.

Reading is two passes over the bag: the first reads only TF and odometry (small messages, kept in
compact arrays), the second streams the scan topic one message at a time, so memory does not grow with
the number of scans. Scans whose stamp is not after the previous scan's are skipped and counted
(``stats.skipped_backwards_stamps`` / ``skipped_duplicate_stamps``); one warning on the
``coopslam.datasets`` logger reports them when iteration ends. LaserScan beams that are NaN, negative or
below ``range_min`` are counted in ``stats.invalid_beams``, beams at or beyond ``range_max`` (or inf) in
``stats.max_range_beams``; cloud points with a non-finite coordinate are dropped and counted in a note.
"""

from __future__ import annotations

import logging
import math
from array import array
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import ConfigError, InputError
from ...rotation import quat_to_matrix, quaternion_to_yaw
from ...types import ReadStats, Scan
from ..cloud import (
    LIVOX_MSGTYPES,
    CloudProjection,
    decode_livox,
    decode_livox_raw,
    decode_pointcloud2,
    project_cloud,
)
from ..base import Frames
from ..options import DatasetOptions
from ..tf import TfBuffer, TfError, Transform, normalize_frame
from .reader import deserialize, header_stamp, messages, open_reader
from .topics import (
    SCAN_TYPES,
    TF_TOPICS,
    TF_TYPES,
    BagMotion,
    BagPlan,
    OdomTrack,
    ancestors,
    choose_odometry_topic,
    choose_scan_topic,
    plan_reading,
    read_summary,
)

__all__ = ["RosbagDataset", "DEFAULT_LASER_MAX_RANGE", "TF_TOLERANCE"]

log = logging.getLogger("coopslam.datasets")

TF_TOLERANCE = 0.5  # s: a dynamic TF link held this far beyond its history
DEFAULT_LASER_MAX_RANGE = 80.0


class RosbagDataset:
    """A ROS 1 or ROS 2 bag as a :class:`~coopslam.datasets.base.Dataset`: iterate to stream its scans.

    Construction opens the bag once and chooses the scan and odometry topics (InputError when it cannot);
    :meth:`plan` reads TF and odometry (pass 1, cached) and says which frames will be used
    (:func:`~coopslam.datasets.rosbag.topics.plan_reading`). ``expected_scans``: the scan topic's message
    count (scans the reader skips make the count read smaller). :attr:`frames`: the frames the plan uses.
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
        self.expected_scans: int | None = self.scan.count  # messages on the scan topic, from the bag's index
        self._odom_choice = choose_odometry_topic(self.summary, self.options)
        self.projection = CloudProjection.from_options(self.options) if self.scan_kind != "laserscan" else None
        self._motion: BagMotion | None = None
        self._plan: BagPlan | None = None
        self._track: OdomTrack | None = None

    @property
    def frames(self) -> Frames:
        """The base, odometry and scan frames of :meth:`plan` (a cloud becomes a scan in the base frame;
        without odometry, or a frame named in the bag, the default ``odom``)."""
        plan = self.plan()
        laser = plan.base_frame if plan.scan_kind != "laserscan" or not plan.scan_frame else plan.scan_frame
        return Frames(base=plan.base_frame, odom=plan.odom_frame or Frames.odom, laser=laser)

    def __repr__(self) -> str:
        return f"RosbagDataset({str(self.path)!r}, scan_topic={self.scan.name!r})"

    # -- pass 1 -----------------------------------------------------------------------------------

    def _read_motion(self) -> BagMotion:
        src = self.path
        tf = TfBuffer(tolerance=TF_TOLERANCE)
        odom = array("d")
        odom_frame = odom_child = None
        n_odom = rejected = 0
        scan_frame = ""
        odom_topic = self._odom_choice if self._odom_choice not in (None, "tf", "none") else None
        with open_reader(src) as reader:
            conns = reader.connections
            scan_conns = [c for c in conns if c.topic == self.scan.name]
            for conn, bag_ns, raw in messages(src, reader, scan_conns):
                scan_frame = self._scan_header(reader, conn, raw, bag_ns)[1]
                break
            tf_conns = [c for c in conns if c.topic in TF_TOPICS and c.msgtype in TF_TYPES]
            odom_conns = [c for c in conns if odom_topic is not None and c.topic == odom_topic]
            for conn, bag_ns, raw in messages(src, reader, tf_conns + odom_conns):
                msg = deserialize(src, reader, raw, conn, conn.topic)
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
                                stamp = header_stamp(ts.header, bag_ns)
                                tf.add_dynamic(parent, child, stamp, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
                        except ValueError:
                            tf.conflicts += 1
                    continue
                n_odom += 1
                t = header_stamp(msg.header, bag_ns)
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
                    odom_frame, odom_child = normalize_frame(msg.header.frame_id), normalize_frame(msg.child_frame_id)
        arr = np.frombuffer(odom, dtype=np.float64).reshape(-1, 7) if odom else np.zeros((0, 7))
        poses = np.column_stack((arr[:, 1:3], quaternion_to_yaw(arr[:, 3:7])))
        notes = []
        if tf.conflicts:
            notes.append(
                f"{tf.conflicts} TF transforms ignored (a second parent for a frame, a loop, or a bad quaternion)"
            )
        if rejected:
            notes.append(f"{rejected} odometry messages ignored (stamp not after the previous one, or not finite)")
        return BagMotion(
            tf, arr[:, 0].copy(), poses, odom_frame, odom_child, n_odom, rejected, normalize_frame(scan_frame), notes
        )

    def _scan_header(self, reader, conn, raw, bag_ns) -> tuple[float, str]:
        if conn.msgtype in LIVOX_MSGTYPES:
            fast = decode_livox_raw(raw, cdr=reader.is2)
            if fast is not None:
                return (fast[0] * 1e-9 if fast[0] else bag_ns * 1e-9), fast[1]
        msg = deserialize(self.path, reader, raw, conn, conn.topic)
        return header_stamp(msg.header, bag_ns), msg.header.frame_id

    def plan(self) -> BagPlan:
        """Read TF and odometry (once) and return how the bag will be read."""
        if self._plan is None:
            self._motion = self._read_motion()
            self._plan, self._track = plan_reading(
                self._motion, self.scan, self.options, self._odom_choice, str(self.path)
            )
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
            with open_reader(self.path) as reader:
                conns = [c for c in reader.connections if c.topic == self.scan.name]
                for k, (conn, bag_ns, raw) in enumerate(messages(self.path, reader, conns)):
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
        chain = ancestors(tf, frame)
        base_chain = ancestors(tf, plan.base_frame)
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
                msg = deserialize(self.path, reader, raw, conn, source)
                stamp, pts = header_stamp(msg.header, bag_ns), decode_livox(msg)
            return self._cloud_scan(stamp, pts, plan, state, source)
        msg = deserialize(self.path, reader, raw, conn, source)
        stamp = header_stamp(msg.header, bag_ns)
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
