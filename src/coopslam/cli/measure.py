"""``coopslam measure MAP.yaml --from X1,Y1 --to X2,Y2``: the distance between two edges of a map."""

from __future__ import annotations

import argparse
import json

from .arguments import point, real

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "measure",
        help="measure the distance between two edges of a map",
        description=(
            "The distance between the first obstacle face met from FROM looking towards TO and the first met "
            "from TO looking back, located below cell size from the occupancy profile. Both points in the free "
            "space between two walls: the inner width. Points either side of an object: its length. "
            "Negative coordinates as --from -1.5,2 or --from=-1.5,2."
        ),
    )
    p.add_argument("map", metavar="MAP.yaml", help="map_server map")
    p.add_argument("--from", dest="p_from", type=point, required=True, metavar="X1,Y1", help="first point, m")
    p.add_argument("--to", dest="p_to", type=point, required=True, metavar="X2,Y2", help="second point, m")
    p.add_argument(
        "--band", type=real(ge=1.0), default=3.0, metavar="CELLS",
        help="width of the band of parallel lines, from 1 (one line; default 3)"
    )
    p.add_argument("--threshold", type=real(gt=0.0, le=1.0), default=0.5,
                   help="occupancy of a face, above 0 and at most 1 (default 0.5)")
    p.add_argument(
        "--face", choices=["centre", "boundary"], default="centre",
        help="a face is the centre of the first occupied cell (default) or its boundary",
    )
    p.add_argument(
        "--unknown", choices=["free", "obstacle"], default="free",
        help="unknown cells: seen through (default) or the end of the free space (faces a map leaves unknown)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.measure import measure_line
    from ..io.map_server import read_map

    m = read_map(args.map)
    r = measure_line(
        m, args.p_from, args.p_to, threshold=args.threshold, band=args.band, face=args.face,
        unknown=1.0 if args.unknown == "obstacle" else 0.0,
    )
    if args.json:
        print(json.dumps({"map": str(args.map), **r.as_dict()}))
    else:
        print(f"length: {r.length:.4f} m")
        print(f"edges:  ({r.edge_from[0]:.4f}, {r.edge_from[1]:.4f}) and ({r.edge_to[0]:.4f}, {r.edge_to[1]:.4f})")
    return 0
