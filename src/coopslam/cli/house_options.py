"""The options every simulated hen house shares (``coopslam simulate henhouse`` and ``henhouse3d``): the
output folder, the size preset, a parameters file, the seed and the overrides of single parameters, and
the :class:`~coopslam.sim.params.SimulationParams` they give."""

from __future__ import annotations

import argparse

__all__ = ["OVERRIDES", "add_house_arguments", "simulation_params"]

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


def simulation_params(args: argparse.Namespace):
    """The preset of ``--size``, with the ``--params`` file over it, then each override given."""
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
