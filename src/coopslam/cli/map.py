"""``coopslam map INPUT --out DIR``: build a map and a trajectory from a log or bag."""

from __future__ import annotations

import argparse
from pathlib import Path

from .info import add_bag_arguments, bag_options

__all__ = ["register", "run", "config_from_args"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "map",
        help="map a CARMEN log or ROS bag (map.pgm/.yaml, trajectory.tum, report.json)",
        description="Run the particle-filter SLAM over INPUT and write a map_server map, a TUM trajectory, "
        "the configuration used and a run report into --out. Without INPUT, maps the bundled example log.",
    )
    p.add_argument("input", nargs="?", metavar="INPUT", help="CARMEN log (.clf/.log[.gz]) or ROS bag")
    p.add_argument("--out", "-o", default="coopslam-out", metavar="DIR", help="output folder (default coopslam-out)")
    p.add_argument("--preset", choices=["improved", "gmapping"], help="parameter set (default improved)")
    p.add_argument("--config", metavar="YAML", help="configuration file (e.g. a config.yaml of an earlier run)")
    p.add_argument("--matcher", choices=["plicp", "icp", "hillclimb"], help="scan matcher")
    p.add_argument("--resampler", choices=["classified", "systematic"], help="resampling scheme")
    p.add_argument("--particles", type=int, metavar="N", help="number of particles (default 30)")
    p.add_argument("--resolution", type=float, metavar="M", help="map resolution, m per cell (default 0.05)")
    p.add_argument("--export-resolution", type=float, metavar="M",
                   help="cell size of the written map, drawn from the best trajectory (default: --resolution)")
    p.add_argument("--export-l-free", type=float, metavar="L",
                   help="log-odds of a traversed cell in the written map (default: the filter's, -0.4; "
                        "-0.6 for measuring a hen house: faces where they are, not a few mm towards the laser)")
    p.add_argument("--loops", action=argparse.BooleanOptionalAction, default=None,
                   help="the loop-closing back end: a pose graph over the processed scans, every scan located again "
                        "in its map (backend.enabled; on in the improved preset); --no-loops: the filter alone")
    p.add_argument("--max-range", type=float, metavar="M", help="readings at or beyond are no-hits")
    p.add_argument("--usable-range", type=float, metavar="M", help="beams beyond only clear free space")
    p.add_argument("--no-return-free", type=float, metavar="M",
                   help="beams with no return (at the maximum range) clear free space this far (default: ignored)")
    p.add_argument("--seed", type=int, help="random seed (default 0)")
    p.add_argument("--linear-update", type=float, metavar="M", help="process a scan after this much travel")
    p.add_argument("--angular-update", type=float, metavar="RAD", help="... or this much turning")
    p.add_argument("--temporal-update", type=float, metavar="S", help="... or this much time (<= 0: off)")
    p.add_argument("--fov-steps", choices=["n-1", "n", "gmapping"], help="CARMEN FLASER beam spread over 180 degrees")
    p.add_argument("--fill", choices=["matched", "odometry"],
                   help="poses between processed scans: scan-matched or odometry only")
    p.add_argument("--odometry", choices=["auto", "wheel", "laser"],
                   help="motion input: wheel odometry, or laser odometry (scan-to-map PL-ICP); auto (default): "
                   "wheel when the input has it")
    p.add_argument("--bag-out", metavar="FILE", help="also write the run as a ROS 2 bag (.mcap: one MCAP file): "
                   "/map OccupancyGrid, /trajectory Path, map -> odom TF")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress or summary (progress: a bar on a terminal, plain lines in a pipe or log)")
    add_bag_arguments(p)
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    from ..config import load_config, preset

    if args.config:
        cfg = load_config(args.config)
        if args.preset:
            cfg = preset(args.preset).updated({k: v for k, v in cfg.model_dump().items() if k != "preset"})
    else:
        cfg = preset(args.preset or "improved")
    changes: dict[str, dict] = {}

    def put(section: str, key: str, value) -> None:
        if value is not None:
            changes.setdefault(section, {})[key] = value

    put("matcher", "kind", args.matcher)
    put("resampler", "kind", args.resampler)
    put("filter", "particles", args.particles)
    put("filter", "seed", args.seed)
    put("filter", "linear_update", args.linear_update)
    put("filter", "angular_update", args.angular_update)
    put("filter", "temporal_update", args.temporal_update)
    put("filter", "fill", args.fill)
    put("map", "resolution", args.resolution)
    put("map", "export_resolution", args.export_resolution)
    put("map", "export_l_free", args.export_l_free)
    put("backend", "enabled", args.loops)
    put("input", "max_range", args.max_range)
    put("input", "usable_range", args.usable_range)
    put("input", "no_return_free", args.no_return_free)
    put("input", "flaser_fov_steps", args.fov_steps)
    put("input", "odometry", args.odometry)
    return cfg.updated(changes) if changes else cfg


def run(args: argparse.Namespace) -> int:
    from .. import pipeline
    from ..errors import InputError

    cfg = config_from_args(args)
    if args.input is None:
        src = pipeline.example_log()
    else:
        src = Path(args.input)
    if not src.exists():
        raise InputError(str(src), "no such file or directory")
    progress = not args.quiet
    options = bag_options(args, flaser_fov_steps=cfg.input.flaser_fov_steps, max_range=cfg.input.max_range)
    result = pipeline.run(src, Path(args.out), cfg, progress=progress, options=options,
                          bag_out=Path(args.bag_out) if args.bag_out else None)
    if not args.quiet:
        r = result.report
        print(
            f"{src.name}: {r['scans_read']} scans, {r['scans_processed']} processed, "
            f"{r['filter']['resamplings']} resamplings, {r['wall_seconds']:.1f} s "
            f"(real-time factor {r['real_time_factor'] or 0:.1f}); wrote {args.out}/map.yaml, trajectory.tum"
        )
    return 0
