"""``coopslam simulate henhouse --out DIR``: a simulated hen-house run (log, ground truth, truth file)."""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run"]

# (option, section, field, type, metavar, help): each overrides one field of the preset's parameters.
OVERRIDES = [
    ("--rows", "layout", "rows", int, "N", "cage rows"),
    ("--house-length", "layout", "house_length", float, "M", "inner face to inner face of the end walls"),
    ("--row-length", "layout", "row_length", float, "M", "cage row, end face to end face"),
    ("--aisle-width", "layout", "aisle_width", float, "M", "cage face to cage face"),
    ("--mesh-pass", "layout", "mesh_pass", float, "P", "chance a beam passes a cage face"),
    ("--people", "layout", "people", int, "N", "people walking the cross aisles"),
    ("--birds", "layout", "birds", int, "N", "loose birds"),
    ("--scan-rate", "sensor", "rate_hz", float, "HZ", "scans per second"),
    ("--angular-resolution-deg", "sensor", "angular_resolution_deg", float, "DEG", "between beams (divides 360)"),
    ("--scale-error", "odometry", "scale_error", float, "F", "odometry distance scale error (0.005 = 0.5%%)"),
    ("--heading-drift-deg-per-m", "odometry", "heading_drift_deg_per_m", float, "DEG", "odometry heading drift per m"),
    ("--speed", "path", "speed", float, "M/S", "robot speed"),
    ("--start-jitter", "path", "start_jitter", float, "M",
     "the path is shifted by a seeded offset below this in x and y: walls at a random phase of the map grid"),
]


def add_house_arguments(p: argparse.ArgumentParser) -> None:
    """The options every hen-house world shares: --out, --size, --params, --seed and the overrides."""
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument(
        "--size", choices=["paper", "small", "tiny"], default="paper",
        help="preset house: paper (98 m, default), small (20 m), tiny (10 m, coarse sensor: for tests)",
    )
    p.add_argument(
        "--params", metavar="YAML", help="simulation parameters file (sections layout, sensor, odometry, path)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    for opt, _, _, typ, metavar, text in OVERRIDES:
        p.add_argument(opt, type=typ, default=None, metavar=metavar, help=f"{text} (default: from the preset)")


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


def _params(args: argparse.Namespace):
    import yaml
    from pydantic import ValidationError

    from ..errors import ConfigError, InputError
    from ..sim.params import SimulationParams

    base = SimulationParams.preset(args.size).model_dump()
    if args.params:
        try:
            with open(args.params, encoding="utf-8") as f:
                extra = yaml.safe_load(f) or {}
        except OSError as err:
            raise InputError(args.params, f"cannot read: {err.strerror or err}") from err
        except yaml.YAMLError as err:
            raise InputError(args.params, f"not YAML: {err}") from err
        if not isinstance(extra, dict):
            raise InputError(args.params, "expected a mapping of sections")
        for key, value in extra.items():
            if isinstance(value, dict) and isinstance(base.get(key), dict):
                base[key] = {**base[key], **value}
            else:
                base[key] = value
    for opt, section, name, *_ in OVERRIDES:
        value = getattr(args, opt[2:].replace("-", "_"))
        if value is not None:
            base[section][name] = value
    try:
        return SimulationParams.model_validate(base)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "parameters"
        raise ConfigError(f"{where}: {first['msg']}") from err


def progress_printer(unit: str):
    """A ``progress(done, total)`` callback writing "simulating: NN% (done/total unit)" to stderr: one
    line redrawn on a terminal, a line every 10 % otherwise."""
    tty = sys.stderr.isatty()
    shown = [-1]

    def progress(done: int, total: int) -> None:
        pct = 100 * done // total
        if pct == shown[0] or (not tty and pct % 10 and done != total):
            return
        shown[0] = pct
        end = "\n" if done == total or not tty else ""
        sys.stderr.write(f"{chr(13) if tty else ''}simulating: {pct:3d}% ({done}/{total} {unit}){end}")
        sys.stderr.flush()

    return progress


def run(args: argparse.Namespace) -> int:
    from ..sim.run import simulate_henhouse

    params = _params(args)

    progress = progress_printer("scans")
    res = simulate_henhouse(
        params,
        args.out,
        args.seed,
        log_name="henhouse.clf.gz" if args.gzip else "henhouse.clf",
        progress=None if args.quiet else progress,
    )
    print(f"log:          {res.log}  ({res.n_scans} scans, {res.distance:.1f} m in {res.duration:.1f} s)")
    print(f"ground truth: {res.groundtruth}")
    print(f"truth:        {res.truth}")
    print(f"clearance:    {res.min_clearance:.3f} m at the tightest point")
    return 0
