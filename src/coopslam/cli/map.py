"""``coopslam map INPUT --out DIR``: build a map and a trajectory from a log or bag."""

from __future__ import annotations

import argparse
from pathlib import Path

from .arguments import integer, real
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
    p.add_argument("--preset", choices=["improved", "gmapping"],
                   help="parameter set (default improved; with --config, the file's own preset)")
    p.add_argument("--config", metavar="YAML",
                   help="configuration file (e.g. a config.yaml of an earlier run). Precedence: the preset, then "
                        "the file, then the other flags. With --preset naming another preset than the file's, "
                        "only what the file changes from its own preset is laid over --preset (a file without a "
                        "'preset:' key: every key it sets)")
    p.add_argument("--matcher", choices=["plicp", "icp", "hillclimb"], help="scan matcher")
    p.add_argument("--resampler", choices=["classified", "systematic"], help="resampling scheme")
    p.add_argument("--particles", type=integer(), metavar="N", help="number of particles (default 30)")
    p.add_argument("--resolution", type=real(), metavar="M", help="map resolution, m per cell (default 0.05)")
    p.add_argument("--export-resolution", type=real(), metavar="M",
                   help="cell size of the written map, drawn from the best trajectory (default: --resolution)")
    p.add_argument("--export-l-free", type=real(), metavar="L",
                   help="log-odds of a traversed cell in the written map (default: the filter's, -0.4; "
                        "-0.6 for measuring a hen house: faces where they are, not a few mm towards the laser)")
    p.add_argument("--loops", action=argparse.BooleanOptionalAction, default=None,
                   help="the loop-closing back end: a pose graph over the processed scans, every scan located again "
                        "in its map (backend.enabled; on in the improved preset); --no-loops: the filter alone")
    p.add_argument("--max-range", type=real(), metavar="M", help="readings at or beyond are no-hits")
    p.add_argument("--usable-range", type=real(), metavar="M", help="beams beyond only clear free space")
    p.add_argument("--no-return-free", type=real(), metavar="M",
                   help="beams with no return (at the maximum range) clear free space this far (default: ignored)")
    p.add_argument("--seed", type=integer(ge=0), help="random seed, 0 or more (default 0)")
    p.add_argument("--linear-update", type=real(), metavar="M", help="process a scan after this much travel")
    p.add_argument("--angular-update", type=real(), metavar="RAD", help="... or this much turning")
    p.add_argument("--temporal-update", type=real(), metavar="S", help="... or this much time (<= 0: off)")
    p.add_argument("--fov-steps", choices=["n-1", "n", "gmapping"], help="CARMEN FLASER beam spread over 180 degrees")
    p.add_argument("--fill", choices=["matched", "odometry"],
                   help="poses between processed scans: scan-matched or odometry only")
    p.add_argument("--odometry", choices=["auto", "wheel", "laser"],
                   help="motion input: wheel odometry, or laser odometry (scan-to-map PL-ICP); auto (default): "
                   "wheel when the input has it")
    p.add_argument("--bag-out", metavar="FILE", help="also write the run as a ROS 2 bag (.mcap: one MCAP file): "
                   "/map OccupancyGrid (100 / 0 / -1 as map.pgm), /trajectory Path, TF map -> odom -> base in "
                   "the input's frames (map -> base with laser odometry), /tf_static base -> laser")
    p.add_argument("--bag-scans", action="store_true",
                   help="with --bag-out: the scans too, on /scan (LaserScan), so a replay draws them over the map")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress or summary (progress: a bar on a terminal, plain lines in a pipe or log)")
    add_bag_arguments(p)
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    """The run's configuration: the preset, then the ``--config`` file, then the flags.

    ``--config`` alone: the file, on top of the preset it names (``load_config``). With a ``--preset`` that
    is not the file's, the file's values that differ from its own preset's are laid over ``--preset``
    (a config.yaml written by a run holds every key, so laying all of it over another preset would bring
    the first preset back under the second one's name); a file without a ``preset:`` key lays every key
    it sets."""
    from ..config import load_config, preset

    if args.config:
        cfg = load_config(args.config)
        if args.preset and args.preset != cfg.preset:
            cfg = preset(args.preset).updated(_file_changes(args.config, cfg))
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


def _file_changes(path: str, cfg) -> dict[str, dict]:
    """What the configuration file at ``path`` (read as ``cfg``) sets over a preset: the values it changes
    from its own preset when it names one, else every key it sets."""
    from ..config import preset
    from ..yamlfile import read_yaml

    raw = read_yaml(path) or {}  # read once already by load_config: it is a mapping
    data = cfg.model_dump()
    if "preset" in raw:
        own = preset(cfg.preset).model_dump()
        keys = {section: [k for k in values if values[k] != own[section][k]]
                for section, values in data.items() if isinstance(values, dict)}
    else:
        keys = {section: list(values) for section, values in raw.items() if isinstance(values, dict)}
    return {section: {k: data[section][k] for k in ks} for section, ks in keys.items() if ks}


def run(args: argparse.Namespace) -> int:
    from .. import pipeline
    from ..errors import ConfigError, InputError

    cfg = config_from_args(args)
    if args.bag_scans and not args.bag_out:
        raise ConfigError("--bag-scans needs --bag-out FILE")
    if args.input is None:
        src = pipeline.example_log()
    else:
        src = Path(args.input)
    if not src.exists():
        raise InputError(str(src), "no such file or directory")
    progress = not args.quiet
    options = bag_options(args, flaser_fov_steps=cfg.input.flaser_fov_steps, max_range=cfg.input.max_range)
    result = pipeline.run(src, Path(args.out), cfg, progress=progress, options=options,
                          bag_out=Path(args.bag_out) if args.bag_out else None, bag_scans=args.bag_scans)
    if not args.quiet:
        r = result.report
        print(
            f"{src.name}: {r['scans_read']} scans, {r['scans_processed']} processed, "
            f"{r['filter']['resamplings']} resamplings, {r['wall_seconds']:.1f} s "
            f"(real-time factor {r['real_time_factor'] or 0:.1f}); wrote {args.out}/map.yaml, trajectory.tum"
        )
    return 0
