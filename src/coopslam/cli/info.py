"""``coopslam info BAG``: what a ROS bag holds (topics, types, counts, duration) and how coopslam would read
it (scan topic, odometry, base frame), or why it cannot decide. A CARMEN log is read through and summed up.

:func:`add_bag_arguments` and :func:`bag_options` are shared with other commands that read bags.
"""

from __future__ import annotations

import argparse
import json
import math

from .arguments import real

__all__ = ["register", "run", "add_bag_arguments", "bag_options"]


def add_bag_arguments(parser: argparse.ArgumentParser) -> None:
    """The ROS-bag selection and point-cloud projection options (``--scan-topic`` ... ``--deskew``)."""
    g = parser.add_argument_group("ROS bags")
    g.add_argument("--scan-topic", metavar="TOPIC", help="LaserScan, PointCloud2 or Livox CustomMsg topic")
    g.add_argument(
        "--odom-topic", metavar="TOPIC", help="nav_msgs/Odometry topic, or 'tf' (odom -> base in /tf), or 'none'"
    )
    g.add_argument("--base-frame", metavar="FRAME", help="robot base frame (default: the odometry's child frame)")
    g.add_argument(
        "--min-height", type=real(), metavar="M", help="point clouds: lowest kept point above the floor (default 0.5)"
    )
    g.add_argument(
        "--max-height", type=real(), metavar="M", help="point clouds: highest kept point above the floor (default 1.8)"
    )
    g.add_argument(
        "--cloud-resolution", type=real(), metavar="DEG", help="point clouds: bearing bin width, degrees (default 0.5)"
    )
    g.add_argument("--deskew", action="store_true", help="point clouds: de-skew with per-point times and odometry")


def bag_options(args: argparse.Namespace, **more):
    """A :class:`~coopslam.datasets.options.DatasetOptions` from :func:`add_bag_arguments`' options."""
    from ..datasets.options import DatasetOptions

    res = getattr(args, "cloud_resolution", None)
    return DatasetOptions(
        scan_topic=getattr(args, "scan_topic", None),
        odom_topic=getattr(args, "odom_topic", None),
        base_frame=getattr(args, "base_frame", None),
        min_height=getattr(args, "min_height", None),
        max_height=getattr(args, "max_height", None),
        cloud_angular_resolution=math.radians(res) if res is not None else None,
        deskew=bool(getattr(args, "deskew", False)),
        **more,
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "info",
        help="topics of a ROS bag and how coopslam would read it",
        description=(
            "List a ROS bag's topics, types, message counts and duration, and say which scan topic, odometry "
            "and base frame coopslam would use, or why it cannot decide (exit code 1). A CARMEN log is read "
            "through and its scans counted."
        ),
    )
    p.add_argument("input", metavar="BAG", help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3 (or a CARMEN log)")
    add_bag_arguments(p)
    p.add_argument("--max-range", type=real(), metavar="M", help="readings at or beyond are no-hits")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)


def _is_bag(path) -> bool:
    return path.is_dir() or path.name.lower().endswith((".bag", ".mcap", ".db3"))


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..errors import InputError

    path = Path(args.input)
    if not path.exists():
        raise InputError(str(path), "no such file or directory")
    options = bag_options(args, max_range=args.max_range)
    if not _is_bag(path):
        return _run_log(path, options, args.json)
    from ..datasets.rosbag import RosbagDataset, read_summary

    summary = read_summary(path)
    plan, reason = None, None
    try:
        plan = RosbagDataset(path, options).plan()
    except InputError as err:
        reason = err.message
    if args.json:
        out = {
            "path": str(path),
            "storage": summary.storage,
            "start": summary.start,
            "end": summary.end,
            "duration": summary.duration,
            "messages": summary.message_count,
            "topics": [{"name": t.name, "type": t.msgtype, "count": t.count} for t in summary.topics],
        }
        if plan is not None:
            out["plan"] = {
                "scan_topic": plan.scan_topic,
                "scan_type": plan.scan_type,
                "scan_frame": plan.scan_frame,
                "base_frame": plan.base_frame,
                "odometry": plan.odometry,
                "laser_offset": None if plan.laser_offset is None else [float(v) for v in plan.laser_offset],
                "notes": list(plan.notes),
            }
        else:
            out["cannot_decide"] = reason
        print(json.dumps(out))
    else:
        dur = summary.duration
        print(f"bag:       {path} ({summary.storage})")
        print(f"duration:  {dur:.2f} s, {summary.start:.3f} .. {summary.end:.3f}, {summary.message_count} messages")
        print("topics:")
        wn = max((len(t.name) for t in summary.topics), default=0)
        wt = max((len(t.msgtype) for t in summary.topics), default=0)
        for t in summary.topics:
            rate = f"{(t.count - 1) / dur:8.1f} Hz" if dur > 0 and t.count > 1 else ""
            print(f"  {t.name:<{wn}}  {t.msgtype:<{wt}}  {t.count:>8} msgs {rate}")
        if plan is not None:
            print("would use:")
            for line in plan.describe():
                print(f"  {line}")
        else:
            print(f"would use: cannot decide: {reason}")
    return 0 if plan is not None else 1


def _run_log(path, options, as_json: bool) -> int:
    from ..datasets.base import open_dataset

    ds = open_dataset(path, options)
    first = last = None
    n = 0
    beams: set[int] = set()
    for scan in ds:
        first = scan.stamp if first is None else first
        last = scan.stamp
        n += 1
        beams.add(scan.n_beams)
    stats = ds.stats.as_dict()
    if as_json:
        print(
            json.dumps(
                {"path": str(path), "scans": n, "start": first, "end": last, "beams": sorted(beams), "stats": stats}
            )
        )
        return 0
    print(f"log:       {path}")
    if first is not None:
        print(f"duration:  {last - first:.2f} s, {first:.3f} .. {last:.3f}")
    print(f"scans:     {n} ({', '.join(str(b) for b in sorted(beams))} beams)")
    for k, v in stats.items():
        if v and k != "scans":
            print(f"{k}: {v}")
    return 0
