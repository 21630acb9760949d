"""Streaming reader of CARMEN logs (``.clf``, ``.log``; plain or gzipped, gzip found by its magic bytes).

Records read (fields separated by whitespace; ``stamp`` is the field before the hostname)::

    FLASER n r1..rn  x y theta  odom_x odom_y odom_theta  stamp hostname logger_stamp
    RLASER  (same fields; the rear laser)
    ROBOTLASER1 laser_type start_angle field_of_view angular_resolution maximum_range accuracy
        remission_mode n r1..rn m e1..em  laser_x laser_y laser_theta  robot_x robot_y robot_theta
        tv rv forward_safety_dist side_safety_dist turn_axis  stamp hostname logger_stamp
    ODOM x y theta tv rv accel stamp hostname logger_stamp
    PARAM name value hostname stamp
    # comment

Any other record (SYNC, RAWLASER*, TRUEPOS, NMEA...) is counted in ``stats.unknown_records`` and skipped.

Each :class:`~coopslam.types.Scan` carries its own geometry, so a log may mix beam counts:

* FLASER/RLASER spread 180 degrees over their n beams as ``options.flaser_fov_steps`` says: ``"n-1"``
  (angle_min -pi/2, increment pi/(n-1)), ``"n"`` (increment pi/n, angle_min -pi/2 + increment/2) or
  ``"gmapping"`` (GMapping's CARMEN reader: angle_min -pi/2, increment pi/180 for 180 or 181 beams,
  pi/360 for 360 or 361, else pi/(n-1)).
  range_max: ``options.max_range``, else a PARAM (``robot_front_laser_max``...), else 80 m.
* ROBOTLASER1 gives start angle, resolution and maximum range; a smaller ``options.max_range`` wins.

``Scan.odom`` is the robot's odometry pose of the laser line; ``Scan.laser_offset`` is
``odom⁻¹ ⊕ laser_pose`` of the same line unless PARAMs (``robot_frontlaser_offset``,
``..._side_offset``, ``..._angular_offset``; rear: ``robot_rearlaser_...``, pointing backwards) give it.
A laser line whose odometry triple is not finite takes its odometry from the ODOM lines, interpolated
at its stamp; with no ODOM line at all its odom is None.

Scans whose stamp equals or precedes the last scan's are skipped (never reordered) and counted; one
warning on the ``coopslam.datasets`` logger reports them when iteration ends. Raw ranges are kept;
no-hit beams (zero, negative, NaN, inf, at or beyond range_max) are counted in ``stats``.

The file is read line by line: memory does not grow with the log. Bad input raises
:class:`~coopslam.errors.InputError` naming the file and line.
"""

from __future__ import annotations

import bisect
import gzip
import logging
import math
import re
import zlib
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ..errors import ConfigError, InputError
from ..se2 import as_pose, relative, wrap_angle
from ..types import ReadStats, Scan
from .base import Frames
from .options import DatasetOptions

__all__ = ["CarmenLog", "DEFAULT_FLASER_MAX_RANGE", "count_scan_lines"]

log = logging.getLogger("coopslam.datasets")

DEFAULT_FLASER_MAX_RANGE = 80.0
GZIP_MAGIC = b"\x1f\x8b"
UTF8_BOM = b"\xef\xbb\xbf"
MAX_LINE_BYTES = 4 << 20  # longer "lines" mean this is not a CARMEN log
MAX_PENDING = 1000  # scans waiting for a later ODOM line (only for laser lines without odometry)
_ODOM_HISTORY = 64

_RECORD_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")

# PARAM names understood, per laser ("front" = FLASER/ROBOTLASER1, "rear" = RLASER).
_MAX_RANGE_PARAMS = {
    "front": ("robot_front_laser_max", "laser_front_laser_max_range", "laser_front_laser_maxrange"),
    "rear": ("robot_rear_laser_max", "laser_rear_laser_max_range", "laser_rear_laser_maxrange"),
}
_OFFSET_PARAMS = {
    "front": ("robot_frontlaser_offset", "robot_frontlaser_side_offset", "robot_frontlaser_angular_offset"),
    "rear": ("robot_rearlaser_offset", "robot_rearlaser_side_offset", "robot_rearlaser_angular_offset"),
}
_NUMERIC_PARAMS = {name for names in (*_MAX_RANGE_PARAMS.values(), *_OFFSET_PARAMS.values()) for name in names}


@dataclass
class _Pending:
    """A scan being assembled; ``odom`` is filled later when the line had none."""

    lineno: int
    stamp: float
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_max: float
    odom: np.ndarray | None
    laser_offset: np.ndarray
    needs_odom: bool


class _OdomTrack:
    """The last few ODOM poses, for interpolating odometry of laser lines that carry none."""

    def __init__(self) -> None:
        self.stamps: deque[float] = deque(maxlen=_ODOM_HISTORY)
        self.poses: deque[np.ndarray] = deque(maxlen=_ODOM_HISTORY)

    def add(self, stamp: float, pose: np.ndarray) -> bool:
        if self.stamps and stamp <= self.stamps[-1]:
            return False
        self.stamps.append(stamp)
        self.poses.append(pose)
        return True

    @property
    def last_stamp(self) -> float | None:
        return self.stamps[-1] if self.stamps else None

    def held(self) -> np.ndarray | None:
        """The latest pose (held beyond the last ODOM line), None without ODOM lines."""
        return self.poses[-1].copy() if self.poses else None

    def at(self, t: float) -> np.ndarray:
        """Pose at ``t`` <= last stamp: linear in x, y and (wrapped) theta; before the history, its first."""
        stamps = list(self.stamps)
        k = bisect.bisect_left(stamps, t)
        if k == 0:
            return self.poses[0].copy()
        t0, t1 = stamps[k - 1], stamps[k]
        p0, p1 = self.poses[k - 1], self.poses[k]
        u = (t - t0) / (t1 - t0)
        d = p1 - p0
        d[2] = wrap_angle(d[2])
        out = p0 + u * d
        out[2] = wrap_angle(out[2])
        return out


class CarmenLog:
    """A CARMEN log as a :class:`~coopslam.datasets.base.Dataset`: iterate to stream its scans.

    ``stats`` (:class:`~coopslam.types.ReadStats`) is refilled on each iteration. ``expected_scans``:
    the log's laser lines, counted by a byte scan on first use (:func:`count_scan_lines`: Intel's
    16 MB in 0.1 s plain, 0.4 s gzipped, against minutes of mapping); scans the reader skips make the
    count read smaller; None when the file cannot be scanned (the reader then says why).
    """

    def __init__(self, path: str | Path, options: DatasetOptions | None = None) -> None:
        self.path = Path(path)
        self.options = options or DatasetOptions()
        if self.options.flaser_fov_steps not in ("n-1", "n", "gmapping"):
            raise ConfigError(f"flaser_fov_steps must be 'n-1', 'n' or 'gmapping', "
                              f"got {self.options.flaser_fov_steps!r}")
        mr = self.options.max_range
        if mr is not None and not (math.isfinite(mr) and mr > 0):
            raise ConfigError(f"max_range must be a positive number of metres, got {mr!r}")
        if not self.path.is_file():
            raise InputError(str(self.path), "no such file" if not self.path.exists() else "not a file")
        name = self.path.name
        for suffix in (".gz", ".clf", ".log", ".carmen"):
            name = name[: -len(suffix)] if name.lower().endswith(suffix) and len(name) > len(suffix) else name
        self.name = name
        self.stats = ReadStats()
        self._expected: int | None | bool = False  # False: not counted yet
        self.frames = Frames()  # a log names no frames: the defaults

    @property
    def expected_scans(self) -> int | None:
        if self._expected is False:
            try:
                f, raw = self._open()
            except InputError:
                self._expected = None
            else:
                try:
                    self._expected = count_scan_lines(f)
                except (OSError, EOFError, zlib.error, gzip.BadGzipFile):
                    self._expected = None
                finally:
                    f.close()
                    raw.close()
        return self._expected  # type: ignore[return-value]

    def __repr__(self) -> str:
        return f"CarmenLog({str(self.path)!r})"

    # -- reading --------------------------------------------------------------------------------

    def _open(self) -> tuple[BinaryIO, BinaryIO]:
        """(stream to read lines from, the underlying file to close)."""
        src = str(self.path)
        try:
            raw = open(self.path, "rb")  # noqa: SIM115
        except OSError as err:
            raise InputError(src, f"cannot open: {err.strerror or err}") from err
        try:
            magic = raw.read(2)
            raw.seek(0)
        except OSError as err:
            raw.close()
            raise InputError(src, f"cannot read: {err.strerror or err}") from err
        if magic == GZIP_MAGIC:
            return gzip.GzipFile(fileobj=raw, mode="rb"), raw  # type: ignore[return-value]
        return raw, raw

    def _lines(self) -> Iterator[tuple[int, str]]:
        """(line number, text) for each line, decoding and checking as it goes."""
        src = str(self.path)
        f, raw_file = self._open()
        try:
            lineno = 0
            while True:
                try:
                    raw = f.readline(MAX_LINE_BYTES)
                except (EOFError, zlib.error, gzip.BadGzipFile) as err:
                    raise InputError(
                        src, f"truncated or corrupt gzip data after line {lineno} ({err})", line=lineno
                    ) from err
                except OSError as err:
                    msg = f"cannot read after line {lineno}: {err.strerror or err}"
                    raise InputError(src, msg, line=lineno) from err
                if not raw:
                    return
                lineno += 1
                if lineno == 1 and raw.startswith(UTF8_BOM):
                    raw = raw[len(UTF8_BOM):]  # an editor's byte-order mark, as CRLF line ends are accepted
                if len(raw) >= MAX_LINE_BYTES and not raw.endswith(b"\n"):
                    raise InputError(src, "line too long: not a CARMEN log", line=lineno)
                if b"\0" in raw:
                    raise InputError(src, "not a text file (NUL byte)", line=lineno)
                try:
                    text = raw.decode("utf-8")
                except UnicodeDecodeError as err:
                    raise InputError(src, "not a text file (undecodable bytes)", line=lineno) from err
                yield lineno, text
        finally:
            f.close()
            raw_file.close()

    def __iter__(self) -> Iterator[Scan]:
        self.stats = stats = ReadStats()
        parser = _Parser(self.path, self.options, stats)
        try:
            for lineno, text in self._lines():
                stats.lines += 1
                yield from parser.feed(lineno, text)
            yield from parser.finish()
        finally:
            parser.report_skipped()
        if stats.scans == 0:
            raise InputError(str(self.path), "no laser scans in log")


# the starts of the laser lines the reader turns into scans, each after a line break
_SCAN_LINE_MARKS = (b"\nFLASER ", b"\nRLASER ", b"\nROBOTLASER1 ")
_COUNT_BLOCK = 1 << 22


def count_scan_lines(stream: BinaryIO) -> int:
    """How many lines of ``stream`` (bytes, read to its end) start a FLASER, RLASER or ROBOTLASER1
    record: ``bytes.count`` over blocks, without parsing."""
    n = 0
    tail = b"\n"  # the start of the file starts a line
    keep = max(len(m) for m in _SCAN_LINE_MARKS) - 1
    first = True
    while block := stream.read(_COUNT_BLOCK):
        if first and block.startswith(UTF8_BOM):  # skipped by the reader too
            block = block[len(UTF8_BOM):]
        first = False
        buf = tail + block
        # a mark wholly inside the tail was counted with the block before
        n += sum(buf.count(m) - tail.count(m) for m in _SCAN_LINE_MARKS)
        tail = buf[-keep:]
    return n


class _Parser:
    """Line-by-line state: PARAMs seen, the last scan stamp, ODOM history, scans awaiting odometry."""

    def __init__(self, path: Path, options: DatasetOptions, stats: ReadStats) -> None:
        self.src = str(path)
        self.label = path.name
        self.options = options
        self.stats = stats
        self.params: dict[str, float] = {}
        self.last_scan_stamp: float | None = None
        self.odom = _OdomTrack()
        self.pending: deque[_Pending] = deque()
        self._geometry: dict[int, tuple[float, float]] = {}
        self._reported = False
        self._handlers = {
            "FLASER": self._flaser,
            "RLASER": self._flaser,
            "ROBOTLASER1": self._robotlaser1,
            "ODOM": self._odom_line,
            "PARAM": self._param,
        }

    # -- helpers --------------------------------------------------------------------------------

    def _err(self, lineno: int, message: str) -> InputError:
        return InputError(self.src, message, line=lineno)

    def _floats(self, toks: list[str], start: int, stop: int, what: str, lineno: int) -> np.ndarray:
        try:
            return np.array(toks[start:stop], dtype=np.float64)
        except ValueError:
            for k in range(start, stop):
                try:
                    float(toks[k])
                except ValueError:
                    raise self._err(lineno, f"{toks[0]}: non-numeric {what} {toks[k]!r} (field {k + 1})") from None
            raise

    def _float(self, toks: list[str], k: int, what: str, lineno: int) -> float:
        try:
            return float(toks[k])
        except ValueError:
            raise self._err(lineno, f"{toks[0]}: non-numeric {what} {toks[k]!r} (field {k + 1})") from None

    def _count(self, toks: list[str], k: int, what: str, lineno: int, hint: str = "") -> int:
        if k >= len(toks):
            raise self._err(lineno, f"{toks[0]}: line ends before the {what}{hint}")
        try:
            n = int(toks[k])
        except ValueError:
            raise self._err(
                lineno, f"{toks[0]}: {what} {toks[k]!r} is not an integer (field {k + 1}){hint}"
            ) from None
        if n < 0:
            raise self._err(lineno, f"{toks[0]}: negative {what} {n}")
        return n

    def _stamp(self, toks: list[str], lineno: int) -> float:
        t = self._float(toks, len(toks) - 3, "timestamp", lineno)
        if not math.isfinite(t):
            raise self._err(lineno, f"{toks[0]}: timestamp {toks[-3]!r} is not finite")
        return t

    def _flaser_geometry(self, n: int) -> tuple[float, float]:
        g = self._geometry.get(n)
        if g is None:
            if self.options.flaser_fov_steps == "n-1":
                g = (-math.pi / 2.0, math.pi / (n - 1))
            elif self.options.flaser_fov_steps == "gmapping":
                steps = 180 if n in (180, 181) else 360 if n in (360, 361) else n - 1
                g = (-math.pi / 2.0, math.pi / steps)
            else:
                inc = math.pi / n
                g = (-math.pi / 2.0 + inc / 2.0, inc)
            self._geometry[n] = g
        return g

    def _param_range_max(self, which: str) -> float | None:
        for name in _MAX_RANGE_PARAMS[which]:
            v = self.params.get(name)
            if v is not None and math.isfinite(v) and v > 0:
                return v
        return None

    def _param_offset(self, which: str) -> np.ndarray | None:
        names = _OFFSET_PARAMS[which]
        if not any(name in self.params for name in names):
            return None
        x, y, th = (self.params.get(name, 0.0) for name in names)
        if which == "rear":
            th = th + math.pi
        return np.array([x, y, float(wrap_angle(th))])

    def _offset(self, which: str, laser_pose: np.ndarray, odom: np.ndarray | None) -> np.ndarray:
        p = self._param_offset(which)
        if p is not None:
            return p
        if odom is not None and np.all(np.isfinite(laser_pose)):
            off = relative(odom, laser_pose)
            off[np.abs(off) < 1e-9] = 0.0  # rounding noise of the log's 6 decimals, not an offset
            return off
        return np.array([0.0, 0.0, math.pi if which == "rear" else 0.0])

    # -- records --------------------------------------------------------------------------------

    def _flaser(self, toks: list[str], lineno: int) -> _Pending:
        n = self._count(toks, 1, "number of readings", lineno)
        if n < 2:
            raise self._err(lineno, f"{toks[0]}: {n} readings; a scan needs at least 2")
        expected = n + 11
        if len(toks) != expected:
            raise self._err(
                lineno, f"{toks[0]}: {n} readings announced, so {expected} fields expected, found {len(toks)}"
            )
        ranges = self._floats(toks, 2, 2 + n, "range", lineno)
        poses = self._floats(toks, 2 + n, 8 + n, "pose value", lineno)
        stamp = self._stamp(toks, lineno)
        laser_pose, odom = poses[:3], poses[3:]
        odom_ok = bool(np.all(np.isfinite(odom)))
        which = "rear" if toks[0] == "RLASER" else "front"
        range_max = self.options.max_range or self._param_range_max(which) or DEFAULT_FLASER_MAX_RANGE
        angle_min, inc = self._flaser_geometry(n)
        return _Pending(
            lineno, stamp, ranges, angle_min, inc, float(range_max),
            odom.copy() if odom_ok else None,
            self._offset(which, laser_pose, odom if odom_ok else None),
            needs_odom=not odom_ok,
        )  # fmt: skip

    def _robotlaser1(self, toks: list[str], lineno: int) -> _Pending:
        n = self._count(toks, 8, "number of readings", lineno)
        if n < 1:
            raise self._err(lineno, f"{toks[0]}: a scan needs at least 1 reading")
        m = self._count(toks, 9 + n, "number of remissions", lineno, f"; {n} readings announced: is that right?")
        expected = 9 + n + 1 + m + 14
        if len(toks) != expected:
            raise self._err(
                lineno,
                f"{toks[0]}: {n} readings and {m} remissions announced, so {expected} fields expected, "
                f"found {len(toks)}",
            )
        head = self._floats(toks, 1, 8, "header value", lineno)
        start_angle, res, max_range = float(head[1]), float(head[3]), float(head[4])
        if not (math.isfinite(start_angle) and math.isfinite(res)):
            raise self._err(lineno, f"{toks[0]}: start angle and angular resolution must be finite")
        ranges = self._floats(toks, 9, 9 + n, "range", lineno)
        k = 10 + n + m
        poses = self._floats(toks, k, k + 6, "pose value", lineno)
        self._floats(toks, k + 6, k + 11, "velocity/safety value", lineno)
        stamp = self._stamp(toks, lineno)
        laser_pose, odom = poses[:3], poses[3:]
        odom_ok = bool(np.all(np.isfinite(odom)))
        if not (math.isfinite(max_range) and max_range > 0):
            max_range = self._param_range_max("front") or DEFAULT_FLASER_MAX_RANGE
        if self.options.max_range is not None:
            max_range = min(max_range, self.options.max_range)
        return _Pending(
            lineno, stamp, ranges, start_angle, res, max_range,
            odom.copy() if odom_ok else None,
            self._offset("front", laser_pose, odom if odom_ok else None),
            needs_odom=not odom_ok,
        )  # fmt: skip

    def _odom_line(self, toks: list[str], lineno: int) -> None:
        if len(toks) != 10:
            raise self._err(
                lineno, f"ODOM: 10 fields expected (ODOM x y theta tv rv accel stamp host logger), found {len(toks)}"
            )
        pose = self._floats(toks, 1, 7, "value", lineno)[:3]
        stamp = self._stamp(toks, lineno)
        self.stats.odometry_messages += 1
        if np.all(np.isfinite(pose)):
            self.odom.add(stamp, pose)

    def _param(self, toks: list[str], lineno: int) -> None:
        if len(toks) < 3:
            raise self._err(lineno, "PARAM: expected PARAM name value [hostname stamp]")
        name = toks[1]
        if name in _NUMERIC_PARAMS:
            self.params[name] = self._float(toks, 2, f"value of {name}", lineno)

    # -- the stream -----------------------------------------------------------------------------

    def feed(self, lineno: int, text: str) -> Iterator[Scan]:
        toks = text.split()
        if not toks:
            return
        kind = toks[0]
        if kind.startswith("#"):
            self.stats.comments += 1
            return
        handler = self._handlers.get(kind)
        if handler is None:
            if not _RECORD_NAME.match(kind):
                raise self._err(lineno, f"malformed line: {kind[:40]!r} is not a record name")
            self.stats.unknown_records[kind] = self.stats.unknown_records.get(kind, 0) + 1
            return
        item = handler(toks, lineno)
        if item is None:  # ODOM or PARAM
            if kind == "ODOM":
                yield from self._release(final=False)
            return
        if self.last_scan_stamp is not None and item.stamp <= self.last_scan_stamp:
            if item.stamp == self.last_scan_stamp:
                self.stats.skipped_duplicate_stamps += 1
            else:
                self.stats.skipped_backwards_stamps += 1
            return
        self.last_scan_stamp = item.stamp
        self.pending.append(item)
        yield from self._release(final=False)

    def finish(self) -> Iterator[Scan]:
        yield from self._release(final=True)

    def _release(self, final: bool) -> Iterator[Scan]:
        """Emit pending scans in order, as soon as their odometry is known (or cannot become known)."""
        while self.pending:
            head = self.pending[0]
            if head.needs_odom:
                last = self.odom.last_stamp
                if last is not None and head.stamp <= last:
                    head.odom = self.odom.at(head.stamp)
                elif final or len(self.pending) > MAX_PENDING:
                    head.odom = self.odom.held()
                else:
                    return
            self.pending.popleft()
            yield self._scan(head)

    def _scan(self, p: _Pending) -> Scan:
        r = p.ranges
        with np.errstate(invalid="ignore"):
            finite = np.isfinite(r)
            self.stats.invalid_beams += int(np.count_nonzero(~finite | (r <= 0.0)))
            self.stats.max_range_beams += int(np.count_nonzero(finite & (r >= p.range_max)))
        r.flags.writeable = False
        self.stats.scans += 1
        return Scan(
            stamp=p.stamp,
            ranges=r,
            angle_min=p.angle_min,
            angle_increment=p.angle_increment,
            range_min=0.0,
            range_max=p.range_max,
            odom=None if p.odom is None else as_pose(p.odom),
            laser_offset=as_pose(p.laser_offset),
            source=f"{self.label}:{p.lineno}",
        )

    def report_skipped(self) -> None:
        """One warning for all skipped out-of-order scans (called once, when iteration ends)."""
        if self._reported:
            return
        self._reported = True
        back, dup = self.stats.skipped_backwards_stamps, self.stats.skipped_duplicate_stamps
        if back or dup:
            msg = f"skipped {back} scans with backwards and {dup} with duplicate timestamps"
            self.stats.notes.append(msg)
            log.warning("%s: %s", self.src, msg)
