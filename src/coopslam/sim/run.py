"""Simulate a hen house run: the log a robot would record, its true trajectory, and the truth file.

Outputs in ``out_dir``: ``henhouse.clf`` (CARMEN: ``ODOM`` + ``ROBOTLASER1`` per scan, stamps
``start_stamp + k / rate``), ``groundtruth.tum`` (the robot's true poses at the scan stamps, in the
ground-truth frame where the first pose is (0, 0, 0)), ``truth.yaml`` (:mod:`coopslam.evaluation.truth`).
Odometry starts at (0, 0, 0) too. Same parameters and seed → byte-identical files (a plain log;
gzip headers carry the time of writing). :func:`write_run` writes the log and the ground truth of a
drive through any world: the building's (:mod:`coopslam.sim.building_run`) too.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, OutputError
from ..evaluation.truth import HenhouseTruth, TruthLine, TruthQuantity, write_truth
from ..io.tum import write_tum
from ..progress import SILENT, Progress
from ..se2 import compose, inverse, relative, transform_points, wrap_angle
from ..types import Trajectory
from .henhouse import OUTLINE_KINDS, Henhouse
from .odometry import simulate_odometry
from .params import MAP_RESOLUTION, OdometryParams, SensorParams, SimulationParams
from .path import Route, route_clearance, smooth_route
from .sensor import ANGLE_MIN, scan_ranges
from .world import World

__all__ = ["SimulationResult", "RunLog", "simulate_henhouse", "plan_route", "henhouse_truth", "measurable_lines",
           "write_run"]

CLEARANCE_STEP = 0.25  # metres of route between clearance checks
# Which measuring lines a run along the route can measure (measurable_lines): each face of a line must
# be driven past (the route comes within FACED_WITHIN of the free stretch in front of it) or else be
# seen from at least MIN_VIEWS of the scans a run processes (every PROCESS_STEP m or PROCESS_TURN rad),
# unobstructed, with beams at most one measuring cell apart on it. With an odd count of aisles the
# route comes back along the far cross aisle, and the first row's near end is only glimpsed from the
# aisles beside it; with the tiny house's coarse sensor (1 degree, 2 Hz) a map drawn from the
# ground-truth poses leaves gaps in that end panel, and its row-length lines read through them to a
# cage divider 0.6-2 m on in 4 of 6 seeds (docs/RESULTS.md, "Measuring lines a run can measure").
FACED_WITHIN = 0.25  # m
MIN_VIEWS = 2
PROCESS_STEP, PROCESS_TURN = 1.0, 0.5  # GMapping's linear and angular update


@dataclass(frozen=True)
class SimulationResult:
    log: Path
    groundtruth: Path
    truth: Path
    n_scans: int
    distance: float  # metres driven
    duration: float  # seconds
    min_clearance: float  # metres between the robot's outline and the nearest obstacle


def path_offset(params: SimulationParams, rng: np.random.Generator) -> np.ndarray:
    """The shift (x, y) of the whole path in the house frame: uniform in [0, path.start_jitter)^2."""
    return rng.uniform(0.0, 1.0, 2) * params.path.start_jitter


def plan_route(house: Henhouse, params: SimulationParams, offset=(0.0, 0.0)) -> tuple[Route, float]:
    """The smoothed route in the house frame, placed: its corner points shifted by ``offset`` (x, y; see
    :func:`path_offset`), so that every pose taken from it is placed; and its smallest clearance.
    ConfigError when the robot does not fit."""
    try:
        corners = house.route(params.path) + np.asarray(offset, dtype=np.float64)
        route = smooth_route(corners, params.path.turn_radius)
    except ValueError as err:
        raise ConfigError(str(err)) from err
    n = int(np.ceil(route.length / CLEARANCE_STEP)) + 1
    check = route.poses(np.linspace(0.0, route.length, n))
    p = params.path
    gap, at = route_clearance(house.static_world(), check, p.robot_length, p.robot_width)
    if gap < p.min_clearance:
        x, y, _ = check[at]
        raise ConfigError(
            f"the robot ({p.robot_length} x {p.robot_width} m) comes within {gap:.3f} m of an obstacle at "
            f"({x:.2f}, {y:.2f}) in the house frame (min_clearance {p.min_clearance} m)"
        )
    return route, gap


def measurable_lines(house: Henhouse, lines, route: Route, params: SimulationParams, cell: float = MAP_RESOLUTION
                     ) -> list:
    """The ``lines`` (checked, with their edges; house frame) whose every face a run along ``route``
    drives past or sees densely enough to map (see :data:`FACED_WITHIN`, :data:`MIN_VIEWS`); ``cell``:
    the measured map's cell size. A face is taken as square to its line, as every truth line's is."""
    world = house.static_world()
    sensor = params.sensor
    path = route.poses(np.arange(0.0, route.length + CLEARANCE_STEP, 0.5 * FACED_WITHIN))[:, :2]
    reach = float(np.hypot(house.length, house.width)) + 1.0
    glimpsed = []  # (line index, face point, unit vector from the face back along the line)
    for k, ln in enumerate(lines):
        for edge, start in ((ln.edge_from, ln.p_from), (ln.edge_to, ln.p_to)):
            e = np.asarray(edge, dtype=np.float64)
            u = (np.asarray(start) - e) / np.hypot(*(np.asarray(start) - e))
            free = float(world.cast_rays(e + 1e-6 * u, [np.arctan2(u[1], u[0])], reach).ranges[0])
            t = np.clip((path - e) @ u, 0.0, free if np.isfinite(free) else reach)
            if np.hypot(*(path - (e + t[:, None] * u)).T).min() > FACED_WITHIN:
                glimpsed.append((k, e, u))
    if not glimpsed:
        return list(lines)
    faces = np.array([e for _, e, _ in glimpsed])
    normals = np.array([u for _, _, u in glimpsed])
    step = np.radians(sensor.angular_resolution_deg)
    views = np.zeros(len(glimpsed), dtype=np.int64)
    for laser in compose(_processed(route.sample(params.path.speed, sensor.rate_hz)), np.asarray(sensor.offset)):
        v = faces - laser[:2]
        d = np.hypot(v[:, 0], v[:, 1])
        hit = world.cast_rays(laser[:2], np.arctan2(v[:, 1], v[:, 0]), sensor.range_max)
        spacing = d * d * step / np.maximum(np.abs(np.sum(v * normals, axis=1)), 1e-9)  # beam spacing on the face
        views += (d <= sensor.range_max) & (np.abs(hit.ranges - d) < 0.01) & (spacing <= cell)
    dropped = {k for (k, _, _), n in zip(glimpsed, views) if n < MIN_VIEWS}
    return [ln for k, ln in enumerate(lines) if k not in dropped]


def _processed(poses: np.ndarray) -> np.ndarray:
    """The poses a run processes: the first, then each after PROCESS_STEP of travel or PROCESS_TURN of turn."""
    keep = [0]
    for i in range(1, len(poses)):
        d = poses[i] - poses[keep[-1]]
        if np.hypot(d[0], d[1]) >= PROCESS_STEP or abs(wrap_angle(d[2])) >= PROCESS_TURN:
            keep.append(i)
    return poses[keep]


def henhouse_truth(
    house: Henhouse, start: np.ndarray, params: SimulationParams, seed: int | None, files: dict,
    route: Route | None = None,
) -> HenhouseTruth:
    """The truth of ``house`` in the frame of the robot's start pose ``start`` (house frame); with the
    ``route`` driven (house frame), only the lines a run along it can measure (:func:`measurable_lines`)."""
    to_gt = inverse(start)

    def gt(p) -> tuple[float, float]:
        x, y = transform_points(to_gt, np.array([p], dtype=np.float64))[0]
        return float(x), float(y)

    lines = house.checked_truth_lines()
    if route is not None:
        lines = measurable_lines(house, lines, route, params)
    quantities = []
    for name in ("house_length", "aisle_width", "row_length"):
        sel = tuple(
            TruthLine(ln.label, gt(ln.p_from), gt(ln.p_to), gt(ln.edge_from), gt(ln.edge_to))
            for ln in lines
            if ln.quantity == name
        )
        if sel:
            quantities.append(TruthQuantity(name, house.true_length(name), sel, house.unknown_value(name)))
    world = house.static_world()
    keep = np.isin(world.segment_kind, [world.kinds.index(k) for k in OUTLINE_KINDS if k in world.kinds])
    seg = world.segments[keep]
    seg_gt = np.hstack((transform_points(to_gt, seg[:, :2]), transform_points(to_gt, seg[:, 2:])))
    ckeep = np.isin(world.circle_kind, [world.kinds.index(k) for k in OUTLINE_KINDS if k in world.kinds])
    circ = world.circles[ckeep]
    circ_gt = np.column_stack((transform_points(to_gt, circ[:, :2]), circ[:, 2])) if circ.size else circ
    return HenhouseTruth(
        quantities=tuple(quantities),
        lengths=house.lengths(),
        start_in_house=(float(start[0]), float(start[1]), float(start[2])),
        outline_segments=seg_gt,
        outline_segment_kinds=tuple(world.kinds[k] for k in world.segment_kind[keep]),
        outline_circles=circ_gt.reshape(-1, 3),
        outline_circle_kinds=tuple(world.kinds[k] for k in world.circle_kind[ckeep]),
        files=files,
        seed=seed,
        params=params.model_dump(mode="json"),
    )


def prepare_run(rng: np.random.Generator | int, out_dir: str | Path):
    """The start every simulation shares: the seed (None for a given Generator), the world, sensor,
    odometry and path-placement random streams spawned in that order, and the created output folder."""
    seed = rng if isinstance(rng, (int, np.integer)) else None
    if seed is not None and seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed}")
    gen = np.random.default_rng(rng) if seed is not None else rng
    streams = gen.spawn(4)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{out}: cannot create: {err.strerror or err}") from err
    return seed, streams, out


@dataclass(frozen=True, eq=False)
class RunLog:
    """What :func:`write_run` wrote. stamps: float64 (n,); truth, odometry: float64 (n, 3), the robot's
    true and odometry poses in the ground-truth frame (both start at (0, 0, 0))."""

    log: Path
    groundtruth: Path
    stamps: np.ndarray
    truth: np.ndarray
    odometry: np.ndarray


def write_run(
    log_path: Path,
    world: World,
    true_poses: np.ndarray,
    sensor: SensorParams,
    odometry: OdometryParams,
    rng_sensor: np.random.Generator,
    rng_odom: np.random.Generator,
    *,
    start_stamp: float,
    comment: str,
    angle_min: float = ANGLE_MIN,
    progress: Progress = SILENT,
) -> RunLog:
    """Drive ``true_poses`` (n, 3; the world's frame, one per scan at ``sensor.rate_hz``) through
    ``world``: the CARMEN log at ``log_path`` (ODOM + ROBOTLASER1 per scan, beam 0 at ``angle_min``
    in the laser frame) and ``groundtruth.tum`` beside it. Odometry draws from ``rng_odom`` first,
    then each scan from ``rng_sensor`` in turn. progress: counts the scans written, towards their total."""
    from ..datasets.carmen_writer import CarmenWriter, format_robotlaser1

    start = true_poses[0]
    truth_poses = relative(start, true_poses)
    odom = simulate_odometry(truth_poses, odometry, rng_odom)
    n = true_poses.shape[0]
    stamps = start_stamp + np.arange(n) / sensor.rate_hz
    dt = 1.0 / sensor.rate_hz
    steps = relative(odom[:-1], odom[1:])
    tv = np.concatenate(([0.0], np.hypot(steps[:, 0], steps[:, 1]) / dt))
    rv = np.concatenate(([0.0], steps[:, 2] / dt))
    offset = np.asarray(sensor.offset, dtype=np.float64)
    inc = np.deg2rad(sensor.angular_resolution_deg)

    try:
        with CarmenWriter(log_path) as w:
            w.comment(comment)
            w.param("robot_front_laser_max", float(sensor.range_max))
            progress.reset(total=n)
            for k in range(n):
                t = float(stamps[k] - start_stamp)
                ranges = scan_ranges(world, true_poses[k], sensor, t, rng_sensor, angle_min=angle_min)
                w.odom(odom[k], float(stamps[k]), tv=float(tv[k]), rv=float(rv[k]))
                w.write(
                    format_robotlaser1(
                        ranges,
                        compose(odom[k], offset),
                        odom[k],
                        float(stamps[k]),
                        start_angle=angle_min,
                        angular_resolution=inc,
                        maximum_range=sensor.range_max,
                        accuracy=sensor.range_noise,
                        tv=float(tv[k]),
                        rv=float(rv[k]),
                        hostname=w.hostname,
                    )
                )
                progress.update()
    except BaseException:
        with contextlib.suppress(OSError):  # a partial log would read as a shorter run
            if log_path.is_file():
                log_path.unlink()
        raise

    gt_path = log_path.parent / "groundtruth.tum"
    write_tum(gt_path, Trajectory(stamps, np.column_stack((truth_poses[:, :2], wrap_angle(truth_poses[:, 2])))))
    return RunLog(log_path, gt_path, stamps, truth_poses, odom)


def simulate_henhouse(
    params: SimulationParams,
    out_dir: str | Path,
    rng: np.random.Generator | int = 0,
    *,
    log_name: str = "henhouse.clf",
    progress: Progress = SILENT,
) -> SimulationResult:
    """Simulate the run and write the log, ground truth and truth file into ``out_dir``.

    rng: a generator, or an int seed (recorded in the truth file). Four independent streams are
    spawned from it: movers, sensor, odometry and the path's placement (:func:`path_offset`).
    log_name: ending in ``.gz`` writes a gzipped log.
    progress: counts the scans written, towards their total (:mod:`coopslam.progress`)."""
    seed, (rng_world, rng_sensor, rng_odom, rng_place), out = prepare_run(rng, out_dir)

    house = Henhouse(params.layout)
    offset = path_offset(params, rng_place)
    route, gap = plan_route(house, params, offset)
    true_house = route.sample(params.path.speed, params.sensor.rate_hz)
    world = house.world(rng_world)
    comment = (
        "coopslam simulated hen house: Livox Mid-360 as a 2D scan, wheel odometry\n"
        f"seed {seed if seed is not None else 'from a generator'}; truth in truth.yaml, poses in groundtruth.tum"
    )
    run = write_run(
        out / log_name, world, true_house, params.sensor, params.odometry, rng_sensor, rng_odom,
        start_stamp=params.start_stamp, comment=comment, progress=progress,
    )
    log_path, gt_path, stamps, start = run.log, run.groundtruth, run.stamps, true_house[0]
    files = {"log": log_path.name, "groundtruth": gt_path.name}
    truth = henhouse_truth(house, start, params, None if seed is None else int(seed), files, route)
    truth_path = write_truth(out / "truth.yaml", truth)
    return SimulationResult(
        log_path, gt_path, truth_path, len(stamps), route.distance, float(stamps[-1] - stamps[0]), gap
    )
