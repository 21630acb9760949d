"""The mapping pipeline: read a log, run the filter over it, and produce the map, the trajectory and a
run report. :func:`build_map` does the work in memory; :func:`run` adds the output folder.

Outputs of :func:`write_outputs`: ``map.pgm`` + ``map.yaml`` (map_server), ``map.png`` (map with the
trajectory), ``trajectory.tum`` (one pose per input scan), ``config.yaml``, ``report.json``.
"""

from __future__ import annotations

import json
import logging
import resource
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import Config, MapConfig
from .datasets.base import Dataset, open_dataset
from .datasets.options import DatasetOptions
from .errors import InputError, OutputError
from .filter.laserodom import LaserOdometry
from .filter.rbpf import RBPF
from .io.map_server import map_pixels, write_map
from .io.tum import write_tum
from .mapping.grid import MapSet
from .mapping.image import MapImage
from .progress import start_progress
from .se2 import compose, relative
from .types import Scan, Trajectory

__all__ = ["MappingResult", "build_map", "run", "write_outputs", "warm_up", "dataset_options", "example_log"]

log = logging.getLogger("coopslam.pipeline")


@dataclass
class MappingResult:
    map: MapImage
    trajectory: Trajectory  # one pose per input scan (between processed scans: carried by odometry)
    processed: Trajectory  # the best particle's poses at the processed scans (after the smoother, if on)
    report: dict
    config: Config
    odometry: np.ndarray | None = None  # (n, 3) wheel odometry per input scan, None with laser odometry
    # with build_map(keep_scans=True): the processed scans as the filter inserted them, (sensor, endpoints
    # float32, hit) in the base frame, one per row of ``processed``
    scans: list | None = None


def example_log() -> Path:
    """The small example log bundled with the package (a simulated hen-house aisle)."""
    return Path(__file__).parent / "data" / "example" / "henhouse.clf.gz"


def dataset_options(config: Config, **extra) -> DatasetOptions:
    return DatasetOptions(flaser_fov_steps=config.input.flaser_fov_steps, max_range=config.input.max_range, **extra)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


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
    return time.perf_counter() - t0


def _scan_arrays(scan: Scan, usable: float | None, no_return: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Endpoints (base frame) of the usable beams, which are hits, and counts of (invalid, clipped).
    ``no_return``: beams with no return (at the maximum range, or +inf) become free-space-only endpoints
    this far out (None: they are invalid, as GMapping has it)."""
    r = scan.ranges
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(r) & (r > max(scan.range_min, 0.0)) & (r < scan.range_max)
        free_only = (r >= scan.range_max) & (r > 0) if no_return is not None else np.zeros(r.shape, bool)
    rr = r.copy()
    hit = valid.copy()
    n_clip = 0
    if usable is not None:
        clip = valid & (r > usable)
        n_clip = int(clip.sum())
        rr[clip] = usable
        hit &= ~clip
    if no_return is not None:
        rr[free_only] = no_return if usable is None else min(no_return, usable)
        valid = valid | free_only
    a = scan.angles()[valid]
    rr = rr[valid]
    x, y = rr * np.cos(a), rr * np.sin(a)
    ox, oy, ot = scan.laser_offset
    c, s = np.cos(ot), np.sin(ot)
    pts = np.column_stack((ox + c * x - s * y, oy + s * x + c * y))
    return np.ascontiguousarray(pts), np.ascontiguousarray(hit[valid]), int((~valid).sum()), n_clip


def _spread_gaps(poses: np.ndarray, owner: np.ndarray, rels: np.ndarray, pose_of: dict, span_end: dict) -> None:
    """Fill smoothing, in place: between two processed scans a and b, the scans carried forward
    from a (by odometry or tracking) end at F_b = P_a + span_end[b] instead of P_b; each gets the fraction of the gap
    P_b - F_b (x, y and heading, world frame) that its distance travelled from a is of the whole span."""
    n = owner.shape[0]
    i = 0
    while i < n:
        a = int(owner[i])
        j = i
        while j < n and owner[j] == a:
            j += 1
        if a >= 0 and j < n and int(owner[j]) in span_end and i < j:
            b = int(owner[j])
            f_b = compose(pose_of[a], span_end[b])
            gap = np.asarray(pose_of[b]) - f_b
            gap[2] = (gap[2] + np.pi) % (2 * np.pi) - np.pi
            chain = np.vstack((rels[i:j], span_end[b][None, :]))
            seg = np.hypot(*np.diff(np.vstack((np.zeros(3), chain))[:, :2], axis=0).T)
            total = seg.sum()
            frac = np.cumsum(seg)[:-1] / total if total > 1e-9 else np.linspace(0, 1, j - i + 2)[1:-1]
            for k in range(i + 1 if i == a else i, j):  # the processed scan a itself stays
                poses[k] = poses[k] + frac[k - i] * gap
                poses[k, 2] = (poses[k, 2] + np.pi) % (2 * np.pi) - np.pi
        i = j


def _laser_odometry(config: Config) -> LaserOdometry:
    """The laser-odometry front end of ``--odometry laser``: the filter's matcher settings on a local map."""
    fc = config.filter
    return LaserOdometry(config.matcher, config.map, gate_xy=fc.laser_search_radius, search_xy=fc.laser_window_xy,
                         search_theta=fc.laser_window_theta)


def map_image(maps: MapSet, k: int) -> MapImage:
    """Map k of ``maps`` as occupancy probabilities (NaN where never observed)."""
    lo, origin = maps.dense(k, 0)
    unknown = np.abs(lo) < 1e-6
    unknown &= maps.dense(k, 3)[0] == 0
    p = np.empty(lo.shape, np.float64)  # computed in place: a hen house at 2 cm is millions of cells
    np.negative(lo, out=lo)
    np.exp(lo, out=lo)
    lo += 1.0
    np.divide(1.0, lo, out=p)
    p[unknown] = np.nan
    return MapImage(occupancy=p, resolution=maps.resolution, origin=(origin[0], origin[1], 0.0))


def renders_export(mc: MapConfig) -> bool:
    """Whether the exported map differs from the filter's own (and is drawn again by :func:`render_map`)."""
    return (mc.export_cell_size != mc.resolution or mc.export_free_margin != mc.free_margin
            or mc.export_free_logodds != mc.l_free)


def render_map(scans, poses: np.ndarray, mc: MapConfig) -> MapImage:
    """The exported map: ``scans`` ((sensor, endpoints, hit) in the base frame, as the filter inserted
    them) drawn into one fresh map at ``poses`` with the export settings (cell size, free margin, the
    log-odds of a traversed cell).

    The filter's maps serve its matching: there a free margin hurts (thicker faces pull the matches).
    What a person measures is different: beams that graze a wire-mesh face on their way down an aisle
    clear the face's cells, and a margin that grows at grazing incidence keeps them (``bench/gtposes.py``).
    GMapping's ROS node draws its published map the same way, from the best particle's trajectory."""
    maps = MapSet(1, mc.export_cell_size, mc.tile_size)
    for (sensor, pts, hit), pose in zip(scans, np.asarray(poses, dtype=np.float64)):
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        maps.prepare(pose[None, :], sensor, pts)
        maps.insert(0, pose, sensor, pts, hit, mc.l_occ, mc.export_free_logodds, mc.l_min, mc.l_max,
                    mc.export_free_margin)
    return map_image(maps, 0)


def build_map(dataset: Dataset, config: Config, progress: bool = False, keep_scans: bool = False) -> MappingResult:
    """Run the filter over a dataset. Raises InputError for data it cannot use (no scans, no odometry).
    ``keep_scans``: the result also holds the processed scans (``MappingResult.scans``), e.g. to smooth
    or draw them again."""
    compile_s = warm_up(config)
    rng = np.random.default_rng(config.filter.seed)
    f = RBPF(config, rng)
    fc = config.filter
    usable = config.input.usable_range
    stamps: list[float] = []
    odoms: list[np.ndarray] = []
    owner: list[int] = []  # per input scan: index of the processed scan its relative pose refers to
    rels: list[np.ndarray] = []  # per input scan: pose relative to the best particle's pose at owner
    span_end: dict[int, np.ndarray] = {}  # per processed scan: its carried-forward pose relative to the last one
    first_odoms: list[np.ndarray | None] = []  # odometry of the scans before the first processed one
    mode = config.input.odometry
    laser = mode == "laser"
    notes: list[str] = []
    k_last = -1
    rel = np.zeros(3)
    laser_odometry: LaserOdometry | None = None
    t_laser = 0.0
    moved = turned = 0.0
    prev_odom: np.ndarray | None = None
    last_update_stamp = -np.inf
    invalid_beams = clipped_beams = 0
    t_proc = t_track = 0.0
    n_tracked = 0
    render = renders_export(config.map) or config.smoother.enabled  # a smoothed trajectory needs its own map
    keep = render or keep_scans
    # the processed scans (float32 endpoints) for render_map, when it is needed: they grow with the
    # processed scans, like the trajectory (the paper hen house: 396 scans of 720 beams, 2.6 MB)
    kept: dict[int, tuple] = {}
    bar = start_progress("mapping", "scans", enabled=progress)
    t_start = time.perf_counter()
    for i, scan in enumerate(dataset):
        if scan.odom is None and not laser:
            if mode == "wheel" or prev_odom is not None:
                raise InputError(scan.source or dataset.name, "scan has no odometry (wheel odometry is required "
                                 "here; --odometry laser maps from the laser alone)")
            laser = True
            notes.append("no wheel odometry in the input: laser odometry (scan-to-local-map PL-ICP) used instead")
            log.warning("%s: %s", dataset.name, notes[-1])
        sensor = np.ascontiguousarray(scan.laser_offset[:2])
        pts, hit, n_bad, n_clip = _scan_arrays(scan, usable, config.input.no_return_free)
        usable_scan = int(hit.sum()) >= 3
        if laser:
            if laser_odometry is None:
                laser_odometry = _laser_odometry(config)
            t0 = time.perf_counter()
            odom = laser_odometry.step(scan.stamp, pts, hit, sensor)
            t_laser += time.perf_counter() - t0
        else:
            odom = np.asarray(scan.odom, dtype=np.float64)
        matched_motion = fc.proposal == "matched"
        # the motion noise factor: scan-matched increments, laser odometry, or wheel odometry (1)
        noise_scale = config.motion.matched_scale if matched_motion else config.motion.laser_scale if laser else None
        stamps.append(scan.stamp)
        odoms.append(odom)
        if k_last >= 0:
            guess = compose(rel, relative(prev_odom, odom))
            if (fc.fill == "matched" or fc.proposal == "matched") and usable_scan:
                t0 = time.perf_counter()
                new_rel = f.track(guess, sensor, f.match_points(pts, hit, sensor))
                t_track += time.perf_counter() - t0
                n_tracked += 1
            else:
                new_rel = guess
            step = relative(rel, new_rel)
            moved += float(np.hypot(step[0], step[1]))
            turned += abs(float(step[2]))
            rel = new_rel
        elif odom is not None:
            first_odoms.append(odom)
        prev_odom = odom
        due = k_last < 0 or moved >= fc.linear_update or turned >= fc.angular_update or (
            fc.temporal_update > 0 and scan.stamp - last_update_stamp >= fc.temporal_update)
        if due and usable_scan:
            if k_last >= 0:
                span_end[i] = rel.copy()  # this scan's pose from the previous processed one, before matching
            invalid_beams += n_bad
            clipped_beams += n_clip
            if keep:
                kept[i] = (sensor, pts.astype(np.float32), hit)
            t0 = time.perf_counter()
            if k_last < 0:
                f.process(i, odom, sensor, pts, hit)
            else:
                per_scan = config.motion.draw == "scan"
                move = step if per_scan else rel  # the last step, or the whole motion since the last update
                f.process(i, None if matched_motion else odom, sensor, pts, hit,
                          delta=move if matched_motion else None, scale=noise_scale)
            t_proc += time.perf_counter() - t0
            k_last = i
            rel = np.zeros(3)
            moved = turned = 0.0
            last_update_stamp = scan.stamp
        elif k_last >= 0 and config.motion.draw == "scan":
            t0 = time.perf_counter()
            if matched_motion:
                f.predict(delta=step, scale=noise_scale)
            else:
                f.predict(odom=odom, scale=noise_scale)
            t_proc += time.perf_counter() - t0
        owner.append(k_last)
        rels.append(rel.copy())
        if bar is not None:
            bar.update(1)
            if f.stats.updates and i % 50 == 0:
                bar.set_postfix(processed=f.stats.updates, refresh=False)
    if bar is not None:
        bar.close()
    if not stamps:
        raise InputError(dataset.name, "no laser scans")
    if f.stats.updates == 0:
        raise InputError(dataset.name, "no scan had enough valid beams to map")

    # every input scan's pose: the best particle's pose at its processed scan, composed with the scan's
    # pose relative to it (odometry, or scan-matched with fill "matched")
    idx, best = f.best_path()
    smoothed = None
    if config.smoother.enabled:
        from .posegraph.smoother import smooth  # scipy.sparse: only for a run that smooths

        t0 = time.perf_counter()
        best, smoothed = smooth([kept[int(k)] for k in idx], best, config)
        smoothed = {**smoothed.as_dict(), "seconds": time.perf_counter() - t0}
    pose_of = {int(k): p for k, p in zip(idx, best)}
    stamps_a = np.asarray(stamps)
    own = np.asarray(owner)
    ok = own >= 0
    poses = np.empty((len(stamps), 3))
    poses[ok] = compose(np.array([pose_of[int(k)] for k in own[ok]]), np.asarray(rels)[ok])
    if fc.fill_smoothing:
        _spread_gaps(poses, own, np.asarray(rels), pose_of, span_end)
    if not ok.all():  # scans before the first usable one: carried backwards from it by odometry
        first = int(idx[0])
        before = np.flatnonzero(~ok)
        if len(first_odoms) > before.size:
            o = np.asarray(first_odoms)
            poses[before] = compose(pose_of[first], relative(o[-1], o[: before.size]))
        else:
            poses[before] = pose_of[first]

    stats = dataset.stats
    duration = float(stamps_a[-1] - stamps_a[0]) if len(stamps_a) > 1 else 0.0
    best_tiles = int((f.maps.tables[f.best] >= 0).sum())
    tiles_peak, tile_bytes = f.maps.peak_tiles, f.maps.tile_bytes
    t0 = time.perf_counter()
    if render:
        f.release_maps()  # the particles' maps are done with: free them before drawing the export
        m = render_map([kept[int(k)] for k in idx], best, config.map)
    else:
        m = map_image(f.maps, f.best)
    t_render = time.perf_counter() - t0
    wall = time.perf_counter() - t_start  # reading, filtering and drawing the map
    report = {
        "input": str(dataset.name),
        "preset": config.preset,
        "matcher": config.matcher.kind,
        "resampler": config.resampler.kind,
        "particles": fc.particles,
        "seed": fc.seed,
        "scans_read": len(stamps),
        "scans_processed": f.stats.updates,
        "read": stats.as_dict(),
        "beams_no_hit_at_processed_scans": invalid_beams,
        "beams_clipped_to_usable_range": clipped_beams,
        "filter": {**f.stats.summary(fc.particles), "odometry_scale": f.odometry_scale if fc.odometry_scale else None},
        "compile_seconds": compile_s,
        "wall_seconds": wall,
        "filter_seconds": t_proc,
        "ms_per_processed_scan": 1000.0 * t_proc / max(f.stats.updates, 1),
        "scans_tracked": n_tracked,
        "odometry": "laser" if laser else "wheel",
        "notes": notes,
        "tracking_seconds": t_track,
        "laser_odometry": None if laser_odometry is None else {**vars(laser_odometry.stats), "seconds": t_laser},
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
        "map_drawn_from_trajectory": render,
        "smoother": smoothed,
        "map_render_seconds": t_render,
        "map_area_m2_known": float(np.isfinite(m.occupancy).sum() * m.resolution**2),
    }
    if stats.skipped_backwards_stamps or stats.skipped_duplicate_stamps:
        log.warning("%s: skipped %d backwards and %d duplicate stamps", dataset.name,
                    stats.skipped_backwards_stamps, stats.skipped_duplicate_stamps)
    return MappingResult(map=m, trajectory=Trajectory(stamps_a, poses), processed=Trajectory(stamps_a[idx], best),
                         report=report, config=config,
                         odometry=np.asarray(odoms) if not laser and len(odoms) == len(stamps) else None,
                         scans=[kept[int(k)] for k in idx] if keep_scans else None)


def _check_writable(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".coopslam-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise OutputError(f"{out_dir}: cannot write output folder: {err.strerror or err}") from err


def _draw_png(path: Path, result: MappingResult) -> None:
    from PIL import Image, ImageDraw

    mc = result.config.map
    img = map_pixels(result.map, mc.export_occupied, mc.export_free)
    h, w = img.shape
    scale = max(1, min(4, 2000 // max(h, w, 1)))
    rgb = Image.fromarray(img).convert("RGB").resize((w * scale, h * scale), Image.NEAREST)
    ox, oy, _ = result.map.origin
    res = result.map.resolution
    xy = result.trajectory.poses[:, :2]
    px = (xy[:, 0] - ox) / res * scale
    py = (h - (xy[:, 1] - oy) / res) * scale
    draw = ImageDraw.Draw(rgb)
    if len(px) > 1:
        draw.line(list(zip(px.tolist(), py.tolist())), fill=(220, 30, 30), width=max(1, scale // 2))
    rgb.save(path)


def write_outputs(result: MappingResult, out_dir: str | Path) -> dict[str, Path]:
    """Write every output file of a finished run into ``out_dir``."""
    out_dir = Path(out_dir)
    _check_writable(out_dir)
    mc = result.config.map
    try:
        pgm, yml = write_map(out_dir / "map", result.map, mc.export_occupied, mc.export_free)
        write_tum(out_dir / "trajectory.tum", result.trajectory)
        _draw_png(out_dir / "map.png", result)
        (out_dir / "config.yaml").write_text(result.config.to_yaml())
        (out_dir / "report.json").write_text(json.dumps(result.report, indent=2) + "\n")
    except OSError as err:
        raise OutputError(f"{out_dir}: cannot write outputs: {err.strerror or err}") from err
    return {"pgm": pgm, "yaml": yml, "trajectory": out_dir / "trajectory.tum", "png": out_dir / "map.png",
            "config": out_dir / "config.yaml", "report": out_dir / "report.json"}


def run(input_path: str | Path, out_dir: str | Path | None, config: Config, progress: bool = False,
        dataset: Dataset | None = None, options: DatasetOptions | None = None,
        bag_out: str | Path | None = None) -> MappingResult:
    """Map ``input_path`` with ``config``; write the outputs to ``out_dir`` (and a ROS 2 bag to ``bag_out``)
    only on success."""
    if out_dir is not None:
        _check_writable(Path(out_dir))
    if bag_out is not None:
        _check_writable(Path(bag_out).parent)
    ds = dataset or open_dataset(input_path, options or dataset_options(config))
    result = build_map(ds, config, progress=progress)
    if out_dir is not None:
        write_outputs(result, out_dir)
    if bag_out is not None:
        from .io.mcap import write_bag_out

        try:
            write_bag_out(bag_out, result.map, result.trajectory.stamps, result.trajectory.poses,
                          odom_poses=result.odometry)
        except OSError as err:
            raise OutputError(f"{bag_out}: cannot write bag: {err.strerror or err}") from err
    return result
