"""Simulate a run round an office floor (:mod:`coopslam.sim.building`): the log, the true trajectory,
the truth file, and how far the odometry has drifted when the robot is back at its start.

Outputs in ``out_dir``: ``building.clf`` (CARMEN: ``ODOM`` + ``ROBOTLASER1`` per scan, as
:func:`coopslam.sim.run.write_run` writes them), ``groundtruth.tum`` (true poses at the scan stamps,
the first one (0, 0, 0)) and ``truth.yaml`` (the schema of :mod:`coopslam.evaluation.truth`: corridor widths
and the building's length and width to measure, the walls as outline, the parameters). Same
parameters and seed → byte-identical files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..evaluation.truth import HenhouseTruth, TruthLine, TruthQuantity, write_truth
from ..progress import SILENT, Progress
from ..se2 import inverse, relative, transform_points
from .building import Building
from .building_params import BuildingParams
from .odometry import simulate_odometry
from .run import path_offset, plan_route, prepare_run, write_run

__all__ = ["BuildingResult", "simulate_building", "odometry_gaps", "loop_return", "building_truth"]

QUANTITIES = ("corridor_width", "building_length", "building_width")


@dataclass(frozen=True)
class BuildingResult:
    log: Path
    groundtruth: Path
    truth: Path
    n_scans: int
    distance: float  # metres driven
    duration: float  # seconds
    min_clearance: float  # metres between the robot's outline and the nearest wall
    loop_length: float  # the ring corridor's centre line, metres
    return_index: int  # the scan at which the robot is back at its start, once round the ring
    return_gap: float  # metres from the odometry's position to the true one at that scan
    end_gap: float  # ... at the last scan


def loop_return(truth: np.ndarray, loop_length: float) -> int:
    """Index of the pose of ``truth`` (n, 3) nearest the first pose, among those driven between half a
    lap and one and a half laps from the start: where the robot first comes back round the loop."""
    d = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(truth[:, :2], axis=0).T))))
    window = np.flatnonzero((d >= 0.5 * loop_length) & (d <= 1.5 * loop_length))
    if window.size == 0:
        raise ValueError(f"the route ({d[-1]:.1f} m) does not go once round the loop ({loop_length:.1f} m)")
    off = np.hypot(*(truth[window, :2] - truth[0, :2]).T)
    return int(window[np.argmin(off)])


def _drive(params: BuildingParams, rng_place: np.random.Generator):
    building = Building(params.layout)
    route, gap = plan_route(building, params, path_offset(params, rng_place))
    return building, route, gap, route.sample(params.path.speed, params.sensor.rate_hz)


def odometry_gaps(params: BuildingParams, rng: np.random.Generator | int = 0) -> tuple[float, float]:
    """(return_gap, end_gap) of :class:`BuildingResult` for the same parameters and seed, without
    casting a scan: the route and the odometry from the same random streams as
    :func:`simulate_building` (spawned as :func:`~coopslam.sim.run.prepare_run` spawns them)."""
    gen = np.random.default_rng(rng) if isinstance(rng, (int, np.integer)) else rng
    _, _, rng_odom, rng_place = gen.spawn(4)
    building, _, _, true_poses = _drive(params, rng_place)
    truth = relative(true_poses[0], true_poses)
    odom = simulate_odometry(truth, params.odometry, rng_odom)
    k = loop_return(truth, building.loop_length)
    gaps = np.hypot(*(odom[:, :2] - truth[:, :2]).T)
    return float(gaps[k]), float(gaps[-1])


def simulate_building(
    params: BuildingParams,
    out_dir: str | Path,
    rng: np.random.Generator | int = 0,
    *,
    log_name: str = "building.clf",
    progress: Progress = SILENT,
) -> BuildingResult:
    """Simulate the run and write the log, ground truth and truth file into ``out_dir``.

    rng: a generator, or an int seed (recorded in the truth file); streams spawned as for the hen
    house (the first, for movers, goes unused: nothing moves here). log_name: ``.gz`` gzips it.
    progress: counts the scans written, towards their total (:mod:`coopslam.progress`)."""
    seed, (_, rng_sensor, rng_odom, rng_place), out = prepare_run(rng, out_dir)
    building, route, clearance, true_poses = _drive(params, rng_place)
    laser, lay = params.sensor, params.layout
    comment = (
        f"coopslam simulated building: plan {lay.plan}, ring corridor {lay.loop_length:.1f} m round; "
        f"planar laser {laser.fov_deg:g} deg, wheel odometry\n"
        f"seed {seed if seed is not None else 'from a generator'}; truth in truth.yaml, poses in groundtruth.tum"
    )
    run = write_run(
        out / log_name, building.world(), true_poses, laser, params.odometry, rng_sensor, rng_odom,
        start_stamp=params.start_stamp, comment=comment, angle_min=laser.angle_min, progress=progress,
    )
    files = {"log": run.log.name, "groundtruth": run.groundtruth.name}
    truth = building_truth(building, true_poses[0], params, None if seed is None else int(seed), files)
    truth_path = write_truth(out / "truth.yaml", truth)
    k = loop_return(run.truth, building.loop_length)
    gaps = np.hypot(*(run.odometry[:, :2] - run.truth[:, :2]).T)
    return BuildingResult(
        run.log, run.groundtruth, truth_path, len(run.stamps), route.distance,
        float(run.stamps[-1] - run.stamps[0]), clearance, building.loop_length, k, float(gaps[k]), float(gaps[-1]),
    )


def building_truth(
    building: Building, start: np.ndarray, params: BuildingParams, seed: int | None, files: dict
) -> HenhouseTruth:
    """The truth of ``building`` in the frame of the robot's start pose ``start`` (building frame):
    the measuring lines, every wall as outline, the nominal lengths."""
    to_gt = inverse(start)

    def gt(p) -> tuple[float, float]:
        x, y = transform_points(to_gt, np.array([p], dtype=np.float64))[0]
        return float(x), float(y)

    lines = building.checked_truth_lines()
    quantities = []
    for name in QUANTITIES:
        sel = tuple(
            TruthLine(ln.label, gt(ln.p_from), gt(ln.p_to), gt(ln.edge_from), gt(ln.edge_to))
            for ln in lines
            if ln.quantity == name
        )
        if sel:
            quantities.append(TruthQuantity(name, building.true_length(name), sel, building.unknown_value(name)))
    world = building.static_world()
    seg = world.segments
    seg_gt = np.hstack((transform_points(to_gt, seg[:, :2]), transform_points(to_gt, seg[:, 2:])))
    return HenhouseTruth(
        quantities=tuple(quantities),
        lengths=building.lengths(),
        start_in_house=(float(start[0]), float(start[1]), float(start[2])),
        outline_segments=seg_gt,
        outline_segment_kinds=tuple(world.kinds[k] for k in world.segment_kind),
        outline_circles=np.zeros((0, 3)),
        outline_circle_kinds=(),
        files=files,
        seed=seed,
        params=params.model_dump(mode="json"),
    )
