"""``coopslam eval henhouse TRUTH MAP.yaml [TRAJECTORY]``: a map of a simulated hen house against its truth."""

from __future__ import annotations

import argparse
import json

from .arguments import real

__all__ = ["register", "run"]


def register(eval_subparsers: argparse._SubParsersAction) -> None:
    p = eval_subparsers.add_parser(
        "henhouse",
        help="measure a map of a simulated hen house (house length, aisle width, row length) and the ATE",
        description=(
            "Measure house length, aisle width (cage distance) and cage-row length in MAP.yaml along every line "
            "of the TRUTH file (from `coopslam simulate henhouse`), with each error, the max error and the mean "
            "squared error. With TRAJECTORY (TUM) and the ground truth: the ATE RMSE after a rigid alignment."
        ),
    )
    p.add_argument("truth", metavar="TRUTH", help="truth.yaml of the simulation")
    p.add_argument("map", metavar="MAP.yaml", help="map_server map of the run")
    p.add_argument("trajectory", metavar="TRAJECTORY", nargs="?", help="estimated trajectory, TUM format")
    p.add_argument("--groundtruth", metavar="TUM", help="ground truth (default: the one the truth file names)")
    p.add_argument(
        "--max-dt", type=real(gt=0.0), default=0.05, metavar="S", help="largest pose pairing time gap, s (default 0.05)"
    )
    p.add_argument("--no-align", action="store_true", help="measure along the truth lines as given, not aligned")
    p.add_argument(
        "--band-width", type=real(gt=0.0), default=0.4, metavar="M", help="width of the measuring band, m (default 0.4)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.henhouse import evaluate_henhouse, format_tables
    from ..evaluation.truth import read_truth
    from ..io.map_server import read_map
    from ..io.tum import read_tum

    truth = read_truth(args.truth)
    m = read_map(args.map)
    traj = read_tum(args.trajectory) if args.trajectory else None
    gt = None
    if traj is not None:
        gt_path = args.groundtruth or truth.file("groundtruth", args.truth)
        gt = read_tum(gt_path) if gt_path else None
    ev = evaluate_henhouse(
        truth, m, traj, gt, align_lines=not args.no_align, max_dt=args.max_dt, band_width=args.band_width
    )
    if args.json:
        print(json.dumps({"truth": str(args.truth), "map": str(args.map), **ev.as_dict()}))
    else:
        print(format_tables(ev, f"{args.map} against {args.truth}"), end="")
    return 0
