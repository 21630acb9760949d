"""``coopslam simulate henhouse --out DIR``: a simulated hen-house run (log, ground truth, truth file)."""

from __future__ import annotations

import argparse

from .house_options import add_house_arguments, simulation_params

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate", help="simulate a robot run and write its log", description="Simulate a robot run and write its log."
    )
    worlds = parser.add_subparsers(dest="world", metavar="WORLD")
    worlds.required = True
    p = worlds.add_parser(
        "henhouse",
        help="a layered-cage hen house",
        description=(
            "Simulate the hen-house disinfection robot: a Livox Mid-360 seen as a 2D scan, wheel odometry, "
            "the reciprocating loop through the aisles. Writes DIR/henhouse.clf (CARMEN ODOM + ROBOTLASER1), "
            "DIR/groundtruth.tum and DIR/truth.yaml. Same options and seed, same files."
        ),
    )
    add_house_arguments(p)
    p.add_argument("--gzip", action="store_true", help="write henhouse.clf.gz (not byte-identical between runs)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)

    from . import simulate3d, simulate_building

    simulate3d.register_world(worlds)
    simulate_building.register_world(worlds)


def run(args: argparse.Namespace) -> int:
    from ..progress import start_progress
    from ..sim.run import simulate_henhouse

    params = simulation_params(args)
    with start_progress("simulating", "scans", enabled=not args.quiet) as progress:
        res = simulate_henhouse(
            params,
            args.out,
            args.seed,
            log_name="henhouse.clf.gz" if args.gzip else "henhouse.clf",
            progress=progress,
        )
    print(f"log:          {res.log}  ({res.n_scans} scans, {res.distance:.1f} m in {res.duration:.1f} s)")
    print(f"ground truth: {res.groundtruth}")
    print(f"truth:        {res.truth}")
    print(f"clearance:    {res.min_clearance:.3f} m at the tightest point")
    return 0
