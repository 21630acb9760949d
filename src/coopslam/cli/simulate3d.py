"""``coopslam simulate henhouse3d --out DIR``: the hen-house run in 3D, as a ROS 2 bag (Mid-360 clouds,
odometry, TF), with the ground truth and truth file of the 2D simulator."""

from __future__ import annotations

import argparse

from .arguments import integer
from .house_options import add_house_arguments, simulation_params

__all__ = ["register_world", "run"]


def register_world(worlds: argparse._SubParsersAction) -> None:
    """Add the ``henhouse3d`` world to ``coopslam simulate``'s worlds."""
    p = worlds.add_parser(
        "henhouse3d",
        help="a layered-cage hen house in 3D, as a ROS 2 bag",
        description=(
            "Simulate the hen-house robot with a Livox Mid-360 in 3D: cage tiers, floor and roof, the "
            "non-repetitive pattern (360 x -7..52 deg). Writes DIR/henhouse3d/ (ROS 2 bag: /livox/lidar, /odom, "
            "/tf, /tf_static), DIR/groundtruth.tum and DIR/truth.yaml. Same house, route, movers and odometry as "
            "`simulate henhouse` with the same options and seed. Map it with `coopslam map DIR/henhouse3d --deskew` (to measure it as the 2D "
            "log: --export-resolution 0.025 --export-l-free -0.6, then `coopslam eval henhouse`)."
        ),
    )
    add_house_arguments(p)
    p.add_argument("--format", choices=["pointcloud2", "livox"], default="pointcloud2",
                   help="cloud message: sensor_msgs/PointCloud2 (default) or livox_ros_driver2/CustomMsg")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap", help="bag storage (default mcap)")
    p.add_argument("--points", type=integer(ge=1), default=None, metavar="N", help="points per frame (default 20000)")
    p.add_argument("--frames", type=integer(ge=1), default=None, metavar="N", help="write only the first N frames")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from ..errors import ConfigError
    from ..progress import start_progress
    from ..sim.bag3d import simulate_henhouse_3d
    from ..sim.mid360 import Mid360Params

    params = simulation_params(args)
    try:
        lidar = Mid360Params() if args.points is None else Mid360Params(points_per_frame=args.points)
    except ValidationError as err:
        raise ConfigError(f"--points: {err.errors()[0]['msg']}") from err

    with start_progress("simulating", "frames", enabled=not args.quiet) as progress:
        res = simulate_henhouse_3d(
            params, args.out, args.seed, fmt=args.format, storage=args.storage, frames=args.frames, lidar=lidar,
            progress=progress,
        )
    print(f"bag:          {res.bag}  ({res.n_frames} frames, {res.n_points} points, {res.duration:.1f} s)")
    print(f"ground truth: {res.groundtruth}")
    print(f"truth:        {res.truth}")
    print(f"clearance:    {res.min_clearance:.3f} m at the tightest point")
    return 0
