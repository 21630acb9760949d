"""Streaming SLAM: a :class:`Mapper` takes scans one at a time, gives its map at any time, and its
trajectory, map and run report at the end.

For every scan: its beams become endpoints (:mod:`.scanpoints`); the odometry comes from the scan (wheel)
or from the laser itself (:class:`~coopslam.filter.laserodom.LaserOdometry`); a scan is *processed* by
the particle filter (:class:`~coopslam.filter.rbpf.RBPF`) once the robot moved ``filter.linear_update``
or turned ``filter.angular_update`` since the last one (GMapping's rule), and every other scan only moves
the particles by its odometry (and, with ``filter.fill: matched``, is located against the best map).
With the back end on (``backend.enabled``, :mod:`coopslam.posegraph`), every processed scan also
becomes a node of a pose graph that closes the loops the filter missed, while mapping (on a thread beside
the filter) and at the end; where a solution while mapping explains the current scan far better than the
filter's own trajectory, the filter goes on from it (``backend.reanchor_xy``).
At the end every scan gets its pose (:mod:`.scanposes`), is located again in the final map
(``backend.relocate``), and the exported map is drawn (:mod:`coopslam.mapping.render`).
"""

from __future__ import annotations

import logging
import resource
import time
from dataclasses import dataclass

import numpy as np

from .config import Config
from .errors import InputError
from .filter.laserodom import LaserOdometry
from .filter.odomscale import OdometryScale
from .filter.rbpf import RBPF
from .mapping.image import MapImage
from .mapping.render import map_image, render_map, renders_export
from .posegraph.reanchor import solution_explains_better
from .scanpoints import scan_points
from .scanposes import ScanPoses
from .se2 import compose, relative
from .types import ReadStats, Scan, Trajectory

__all__ = ["Mapper", "MappingResult", "warm_up"]

log = logging.getLogger("coopslam.mapper")


@dataclass
class MappingResult:
    map: MapImage
    trajectory: Trajectory  # one pose per input scan
    processed: Trajectory  # the processed scans' poses (the back end's, if on)
    report: dict
    config: Config
    odometry: np.ndarray | None = None  # (n, 3) wheel odometry per input scan, None with laser odometry
    # with keep_scans: the processed scans as the filter inserted them, (sensor, endpoints float32, hit) in
    # the base frame, one per row of ``processed``
    scans: list | None = None
    # the loop closures the back end kept: pairs of input-scan indices (a submap's anchor scan, the scan
    # found in it), int64 (k, 2)
    loops: np.ndarray | None = None


def warm_up(config: Config) -> float:
    """Compile (or load from numba's cache) every kernel the run will use; returns the seconds spent."""
    t0 = time.perf_counter()
    cfg = config.updated({"filter": {"particles": 2}})
    f = RBPF(cfg, np.random.default_rng(0))
    a = np.linspace(-np.pi, np.pi, 32, endpoint=False)
    pts = np.column_stack((2 * np.cos(a), 2 * np.sin(a)))
    hit = np.ones(len(pts), bool)
    for i in range(3):
        f.process(i, np.array([0.1 * i, 0.0, 0.0]), np.zeros(2), pts, hit)
    f.maps.dense(0)
    if config.backend.enabled:
        from .posegraph.backend import warm_up as backend_warm_up

        backend_warm_up(config)
    return time.perf_counter() - t0


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Mapper:
    """SLAM over a stream of scans (see the module docstring).

    ``name`` labels the input in messages and the report; ``keep_scans``: the result also holds the
    processed scans (:attr:`MappingResult.scans`), e.g. to draw them again."""

    def __init__(self, config: Config, name: str = "input", keep_scans: bool = False):
        self.config = config
        self.name = name
        self.compile_seconds = warm_up(config)
        self.filter = RBPF(config, np.random.default_rng(config.filter.seed))
        self._laser = config.input.odometry == "laser"
        self._laser_odometry: LaserOdometry | None = None
        self._scans = ScanPoses()
        self._odoms: list[np.ndarray] = []
        bc = config.backend
        # a trajectory the back end moved needs its own map
        self._render = renders_export(config.map) or bc.enabled
        # the processed scans (float32 endpoints) kept for drawing the exported map again: they grow with
        # the processed scans, like the trajectory (the paper hen house: 396 scans of 720 beams, 2.6 MB)
        self._keep = self._render or keep_scans
        self._backend = None
        if bc.enabled:
            from .posegraph.background import BackgroundBackend  # scipy.sparse: only for a run that uses it

            self._backend = BackgroundBackend(config)
        # every scan's matched endpoints (float32), to locate it again in the final map
        self._relocate = bc.enabled and bc.relocate
        self._match_points: list[tuple] = []
        self._keep_scans = keep_scans
        self._kept: dict[int, tuple] = {}
        self.notes: list[str] = []
        self._k_last = -1  # index of the last processed scan
        self._rel = np.zeros(3)  # the current scan's pose relative to the best particle's at k_last
        self._prev_odom: np.ndarray | None = None  # the odometry the filter was given at the last scan
        self._prev_raw: np.ndarray | None = None  # ... and the input's
        # the wheel odometry's scale learnt from the matches, and the input's odometry at the last processed scan
        self._odometry_scale = OdometryScale() if config.filter.odometry_scale and not self._laser else None
        self._raw_processed: np.ndarray | None = None
        self._moved = self._turned = 0.0
        self._last_update_stamp = -np.inf
        self._invalid = self._clipped = 0
        self._n_tracked = 0
        self._t = {"filter": 0.0, "tracking": 0.0, "laser": 0.0, "backend": 0.0, "reanchor": 0.0}
        self._reanchors = 0  # times the filter went on from the back end's solution
        self._reanchors_declined = 0  # ... and solutions that did not explain the scan better
        self._finished = False
        self._t_start = time.perf_counter()

    @property
    def scans_added(self) -> int:
        return len(self._scans)

    def add_scan(self, scan: Scan) -> np.ndarray:
        """Take the next scan (stamps in order); returns its pose estimate now (x, y, theta), map frame;
        with the back end on, corrected as the back end stood two processed scans back (it adds its nodes
        on a thread of its own: :mod:`coopslam.posegraph.background`). Raises InputError where the scan
        cannot be used (no odometry where wheel odometry is required)."""
        if self._finished:
            raise RuntimeError("Mapper.add_scan after finish()")
        f, fc = self.filter, self.config.filter
        i = len(self._scans)
        if scan.odom is None and not self._laser:
            if self.config.input.odometry == "wheel" or self._prev_odom is not None:
                raise InputError(scan.source or self.name, "scan has no odometry (wheel odometry is required "
                                 "here; --odometry laser maps from the laser alone)")
            self._laser = True
            self._odometry_scale = None  # laser odometry is the matcher's own: no scale to learn
            self.notes.append("no wheel odometry in the input: laser odometry (scan-to-local-map PL-ICP) used instead")
            log.warning("%s: %s", self.name, self.notes[-1])
        sp = scan_points(scan, self.config.input.usable_range, self.config.input.no_return_free)
        usable = sp.hits >= 3
        raw = self._odometry(scan, sp)
        odom = raw
        if not self._laser:
            self._check_odometry(scan, raw)
            if self._odometry_scale is not None:
                odom = self._odometry_scale.apply(raw)
        self._prev_raw = raw
        # the motion noise factor: laser odometry's, or the wheel odometry's (1)
        noise_scale = self.config.motion.laser_scale if self._laser else None
        self._odoms.append(raw)
        step = np.zeros(3)
        match_pts = None  # the endpoints the filter matches with: tracking and relocation share them
        if self._k_last >= 0:
            guess = compose(self._rel, relative(self._prev_odom, odom))
            if fc.fill == "matched" and usable:
                t0 = time.perf_counter()
                match_pts = f.match_points(sp.pts, sp.hit)
                new_rel = f.track(guess, sp.sensor, match_pts)
                self._t["tracking"] += time.perf_counter() - t0
                self._n_tracked += 1
            else:
                new_rel = guess
            step = relative(self._rel, new_rel)
            self._moved += float(np.hypot(step[0], step[1]))
            self._turned += abs(float(step[2]))
            self._rel = new_rel
        elif odom is not None:
            self._scans.first_odoms.append(odom)
        self._prev_odom = odom
        due = self._k_last < 0 or self._moved >= fc.linear_update or self._turned >= fc.angular_update or (
            fc.temporal_update > 0 and scan.stamp - self._last_update_stamp >= fc.temporal_update)
        t0 = time.perf_counter()
        if due and usable:
            if self._k_last >= 0:
                self._scans.span_end[i] = self._rel.copy()  # this scan's pose from the last processed one
            self._invalid += sp.invalid
            self._clipped += sp.clipped
            if self._keep:
                self._kept[i] = (sp.sensor, sp.pts.astype(np.float32), sp.hit)
            if self._k_last < 0:
                f.process(i, odom, sp.sensor, sp.pts, sp.hit)
            else:
                f.process(i, odom, sp.sensor, sp.pts, sp.hit, scale=noise_scale)
            self._k_last = i
            self._rel = np.zeros(3)
            self._moved = self._turned = 0.0
            self._last_update_stamp = scan.stamp
        elif self._k_last >= 0:
            f.predict(odom=odom, scale=noise_scale)
        self._t["filter"] += time.perf_counter() - t0
        processed = self._k_last == i
        chain = f.best_path()[1] if processed and (self._odometry_scale is not None or self._backend is not None) else None
        if self._odometry_scale is not None and processed:
            if self._raw_processed is not None:
                self._odometry_scale.learn(self._raw_processed, raw, chain[-2], chain[-1])
            self._raw_processed = raw
        if self._backend is not None and processed:
            t0 = time.perf_counter()
            self._backend.add_node(self._kept[i], chain)
            self._t["backend"] += time.perf_counter() - t0
            if self.config.backend.reanchor_xy is not None:
                self._reanchor(chain)
        self._scans.add(scan.stamp, self._k_last, self._rel)
        if self._relocate:
            if match_pts is None and usable:
                match_pts = f.match_points(sp.pts, sp.hit)
            pts = match_pts if usable else np.zeros((0, 2))
            self._match_points.append((sp.sensor, pts.astype(np.float32)))
        if self._k_last < 0:
            return np.zeros(3)
        pose = compose(f.anchor[f.best], self._rel)
        return pose if self._backend is None else self._backend.correct(pose)

    def _reanchor(self, chain: np.ndarray) -> None:
        """Where the back end's latest solution moves the filter's current pose by more than
        ``backend.reanchor_xy`` or ``reanchor_theta``, the filter goes on from that solution: then it
        meets the places it has mapped where the loops put them, not where its own trajectory had them."""
        bc = self.config.backend
        solved = self._backend.solved_chain(chain)
        if solved is None:
            return
        d = relative(chain[-1], solved[-1])
        if np.hypot(d[0], d[1]) <= bc.reanchor_xy and abs(d[2]) <= bc.reanchor_theta:
            return
        t0 = time.perf_counter()
        idx = self.filter.best_path()[0]
        scans = [self._kept[int(k)] for k in idx]
        sensor, pts, hit = scans[-1]
        points = self.filter.match_points(pts, hit)
        if solution_explains_better(scans, chain, solved, sensor, points, self.config, self.filter.matcher.params):
            self.filter.reanchor(idx, solved, scans)
            self._backend.moved_to(solved)
            self._reanchors += 1
        else:
            self._reanchors_declined += 1
        self._t["reanchor"] += time.perf_counter() - t0

    def _check_odometry(self, scan: Scan, odom: np.ndarray) -> None:
        """InputError, naming the scan's file and line, for a wheel odometry pose that is not finite or
        lies farther than ``input.max_odometry_jump`` from the previous scan's: a corrupted pose."""
        where = scan.source or self.name
        if not np.isfinite(odom).all():
            raise InputError(where, f"odometry pose {odom.tolist()} is not finite")
        bound = self.config.input.max_odometry_jump
        if bound is None or self._prev_raw is None:
            return
        jump = float(np.hypot(odom[0] - self._prev_raw[0], odom[1] - self._prev_raw[1]))
        if jump > bound:
            raise InputError(where, f"odometry jumps {jump:.6g} m from the previous scan, more than "
                             f"input.max_odometry_jump ({bound:g} m): a corrupted pose?")

    def _odometry(self, scan: Scan, sp) -> np.ndarray:
        if not self._laser:
            return np.asarray(scan.odom, dtype=np.float64)
        if self._laser_odometry is None:
            fc = self.config.filter
            self._laser_odometry = LaserOdometry(self.config.matcher, self.config.map, gate_xy=fc.laser_search_radius,
                                                 search_xy=fc.laser_window_xy, search_theta=fc.laser_window_theta)
        t0 = time.perf_counter()
        odom = self._laser_odometry.step(scan.stamp, sp.pts, sp.hit, sp.sensor)
        self._t["laser"] += time.perf_counter() - t0
        return odom

    def map(self) -> MapImage:
        """The best particle's map as it stands (the filter's map, at its resolution)."""
        if self._finished:
            raise RuntimeError("Mapper.map after finish(): the result holds the map")
        return map_image(self.filter.maps, self.filter.best)

    def finish(self, read_stats: ReadStats | None = None) -> MappingResult:
        """The run's result: every scan's pose, the exported map and the report (``read_stats``: the
        reader's, for the report). Raises InputError if no scan could be mapped."""
        if self._finished:
            raise RuntimeError("Mapper.finish called twice")
        f, config = self.filter, self.config
        if not len(self._scans):
            raise InputError(self.name, "no laser scans")
        if f.stats.updates == 0:
            raise InputError(self.name, "no scan had enough valid beams to map")
        self._finished = True
        idx, best = f.best_path()
        backend = loops = None
        t0 = time.perf_counter()
        if self._backend is not None:
            result = self._backend.finish(best)
            best = result.poses
            backend = result.report
            loops = np.array([(idx[lp.a], idx[lp.b]) for lp in result.loops], dtype=np.int64).reshape(-1, 2)
        pose_of = {int(k): p for k, p in zip(idx, best)}
        stamps = np.asarray(self._scans.stamps)
        poses = self._scans.poses(pose_of, int(idx[0]), config.filter.fill_smoothing)
        scans = [self._kept[int(k)] for k in idx] if self._keep else None
        if self._relocate:
            from .mapping.render import draw_scans
            from .posegraph.relocate import relocate

            poses, moved = relocate(poses, self._match_points, draw_scans(scans, best, config.map), config)
            best = poses[idx]
            backend["relocate"] = moved.as_dict()
        if backend is not None:
            t_end = time.perf_counter() - t0
            # what the run spent waiting on the back end, and the back end's own work (on its thread too)
            backend["seconds_total"] = self._t["backend"] + t_end
            backend["seconds_busy"] = self._backend.busy_seconds + t_end
            backend["reanchors"] = self._reanchors
            backend["reanchors_declined"] = self._reanchors_declined
            backend["reanchor_seconds"] = self._t["reanchor"]
        best_tiles = int((f.maps.tables[f.best] >= 0).sum())
        tiles_peak, tile_bytes = f.maps.peak_tiles, f.maps.tile_bytes
        t0 = time.perf_counter()
        if self._render:
            f.release_maps()  # the particles' maps are done with: free them before drawing the export
            m = render_map(scans, best, config.map)
        else:
            m = map_image(f.maps, f.best)
        t_render = time.perf_counter() - t0
        wall = time.perf_counter() - self._t_start  # reading, filtering and drawing the map
        report = self._report(read_stats or ReadStats(), stamps, wall, m, backend, t_render, best_tiles,
                              tiles_peak, tile_bytes)
        if read_stats is not None and (read_stats.skipped_backwards_stamps or read_stats.skipped_duplicate_stamps):
            log.warning("%s: skipped %d backwards and %d duplicate stamps", self.name,
                        read_stats.skipped_backwards_stamps, read_stats.skipped_duplicate_stamps)
        odometry = np.asarray(self._odoms) if not self._laser and len(self._odoms) == len(stamps) else None
        return MappingResult(map=m, trajectory=Trajectory(stamps, poses), processed=Trajectory(stamps[idx], best),
                             report=report, config=config, odometry=odometry,
                             scans=scans if self._keep_scans else None, loops=loops)

    def _report(self, stats: ReadStats, stamps: np.ndarray, wall: float, m: MapImage, backend, t_render: float,
                best_tiles: int, tiles_peak: int, tile_bytes: int) -> dict:
        f, config, fc = self.filter, self.config, self.config.filter
        duration = float(stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0
        lo = self._laser_odometry
        return {
            "input": str(self.name),
            "preset": config.preset,
            "matcher": config.matcher.kind,
            "resampler": config.resampler.kind,
            "particles": fc.particles,
            "seed": fc.seed,
            "scans_read": len(stamps),
            "scans_processed": f.stats.updates,
            "read": stats.as_dict(),
            "beams_no_hit_at_processed_scans": self._invalid,
            "beams_clipped_to_usable_range": self._clipped,
            "filter": f.stats.summary(fc.particles),
            "compile_seconds": self.compile_seconds,
            "wall_seconds": wall,
            "filter_seconds": self._t["filter"],
            "ms_per_processed_scan": 1000.0 * self._t["filter"] / max(f.stats.updates, 1),
            "scans_tracked": self._n_tracked,
            "odometry": "laser" if self._laser else "wheel",
            "odometry_scale": None if self._odometry_scale is None else self._odometry_scale.as_dict(),
            "notes": list(self.notes),
            "tracking_seconds": self._t["tracking"],
            "laser_odometry": None if lo is None else {**vars(lo.stats), "seconds": self._t["laser"]},
            "data_duration_seconds": duration,
            "real_time_factor": duration / wall if wall > 0 else None,
            "peak_rss_mb": _peak_rss_mb(),
            "map_tiles_peak": tiles_peak,
            "map_tile_bytes": tile_bytes,
            "map_memory_peak_mb": tiles_peak * tile_bytes / 2**20,
            "map_tiles_best": best_tiles,
            "map_tiles_best_mb": best_tiles * tile_bytes / 2**20,
            "map_size_cells": list(m.shape),
            "map_resolution": m.resolution,
            "map_drawn_from_trajectory": self._render,
            "backend": backend,
            "map_render_seconds": t_render,
            "map_area_m2_known": float(np.isfinite(m.occupancy).sum() * m.resolution**2),
        }
