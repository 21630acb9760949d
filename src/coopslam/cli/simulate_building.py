"""``coopslam simulate building --out DIR``: a run round an office floor whose ring corridor is one
long loop (log, ground truth, truth file), for loop closure."""

from __future__ import annotations

import argparse

from .arguments import integer
from .sim_options import Override, add_overrides, params_from_args

__all__ = ["register_world", "run", "building_params"]

# (option, section, field, type, metavar, help): each overrides one field of the preset's parameters.
OVERRIDES: list[Override] = [
    ("--block-length", "layout", "block_length", float, "M", "the block of rooms inside the ring, along x"),
    ("--block-width", "layout", "block_width", float, "M", "the block of rooms, along y"),
    ("--corridor-width", "layout", "corridor_width", float, "M", "wall to wall"),
    ("--open-doors", "layout", "open_doors", float, "F", "share of the doors standing open"),
    ("--fov-deg", "sensor", "fov_deg", float, "DEG", "laser field of view"),
    ("--angular-resolution-deg", "sensor", "angular_resolution_deg", float, "DEG", "between beams"),
    ("--range-max", "sensor", "range_max", float, "M", "laser range"),
    ("--range-noise", "sensor", "range_noise", float, "M", "range noise, standard deviation"),
    ("--scan-rate", "sensor", "rate_hz", float, "HZ", "scans per second"),
    ("--scale-error", "odometry", "scale_error", float, "F", "odometry distance scale error (0.01 = 1%%)"),
    ("--heading-drift-deg-per-m", "odometry", "heading_drift_deg_per_m", float, "DEG", "odometry heading drift per m"),
    ("--speed", "path", "speed", float, "M/S", "robot speed"),
    ("--laps", "path", "laps", int, "N", "times round the ring"),
    ("--overlap", "path", "overlap", float, "M", "metres on past the start at the end"),
    ("--start-jitter", "path", "start_jitter", float, "M", "the route is shifted by a seeded offset below this"),
]


def register_world(worlds: argparse._SubParsersAction) -> None:
    """Add the ``building`` world to ``coopslam simulate``'s worlds."""
    from ..sim.building_params import BUILDING_SIZES, PLANS

    p = worlds.add_parser(
        "building",
        help="an office floor: a ring corridor round a block of rooms (a loop to close)",
        description=(
            "Simulate a robot with a planar laser (180 deg, 0.5 deg, 30 m) and drifting wheel odometry going round "
            "the ring corridor of an office floor and on past its start: the odometry misses the start by metres. "
            "Writes DIR/building.clf (CARMEN ODOM + ROBOTLASER1), DIR/groundtruth.tum and DIR/truth.yaml "
            "(corridor widths, building length and width: `coopslam eval henhouse` measures them and the ATE). "
            "Same options and seed, same files."
        ),
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument(
        "--size", choices=list(BUILDING_SIZES), default="office",
        help="office (ring 144 m round, default), large (200 m), tiny (40 m, coarse laser: for tests)",
    )
    p.add_argument(
        "--layout", choices=list(PLANS), default=None,
        help="floor plan: ring (one loop, default) or eight (a cross corridor too: two loops, two junctions)",
    )
    p.add_argument("--params", metavar="YAML", help="parameters file (sections layout, sensor, odometry, path)")
    p.add_argument("--seed", type=integer(ge=0), default=0, help="random seed, 0 or more (default 0)")
    add_overrides(p, OVERRIDES)
    p.add_argument("--gzip", action="store_true", help="write building.clf.gz (not byte-identical between runs)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def building_params(args: argparse.Namespace):
    """The preset of ``--size``, then the ``--params`` file's sections, then ``--layout`` and the overrides."""
    from ..sim.building_params import BuildingParams

    return params_from_args(args, BuildingParams, [("--layout", "layout", "plan"), *OVERRIDES])


def run(args: argparse.Namespace) -> int:
    from ..progress import start_progress
    from ..sim.building_run import simulate_building

    params = building_params(args)
    with start_progress("simulating", "scans", enabled=not args.quiet) as progress:
        res = simulate_building(
            params,
            args.out,
            args.seed,
            log_name="building.clf.gz" if args.gzip else "building.clf",
            progress=progress,
        )
    print(f"log:          {res.log}  ({res.n_scans} scans, {res.distance:.1f} m in {res.duration:.1f} s)")
    print(f"ground truth: {res.groundtruth}")
    print(f"truth:        {res.truth}")
    print(f"loop:         {res.loop_length:.1f} m round ({params.layout.plan})")
    print(f"odometry:     {res.return_gap:.2f} m off the truth back at the start (scan {res.return_index}), "
          f"{res.end_gap:.2f} m at the end")
    print(f"clearance:    {res.min_clearance:.3f} m at the tightest point")
    return 0
