"""The options every simulated hen house shares (``coopslam simulate henhouse`` and ``henhouse3d``): the
output folder, the size preset, a parameters file, the seed and the overrides of single parameters, and
the :class:`~coopslam.sim.params.SimulationParams` they give (merged as :mod:`coopslam.cli.sim_options` does)."""

from __future__ import annotations

import argparse

from .arguments import integer
from .sim_options import Override, add_overrides, params_from_args

__all__ = ["OVERRIDES", "add_house_arguments", "simulation_params"]

# (option, section, field, type, metavar, help): each overrides one field of the preset's parameters.
OVERRIDES: list[Override] = [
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
    p.add_argument("--seed", type=integer(ge=0), default=0, help="random seed, 0 or more (default 0)")
    add_overrides(p, OVERRIDES)


def simulation_params(args: argparse.Namespace):
    """The preset of ``--size``, with the ``--params`` file over it, then each override given."""
    from ..sim.params import SimulationParams

    return params_from_args(args, SimulationParams, OVERRIDES)
