"""``coopslam eval``: metrics of an estimated trajectory.

Each metric is a sub-subcommand. ``relations`` lives here; other metrics live in their own modules of
this package, listed in :data:`METRICS`, each with ``register(subparsers)`` adding one parser to the
``eval`` subparsers (e.g. ``coopslam/cli/eval_henhouse.py`` for ``eval henhouse``). A listed module
that does not exist is skipped.
"""

from __future__ import annotations

import argparse
import json

from . import register_modules
from .arguments import real

__all__ = ["register", "METRICS"]

# Metric modules registered after ``relations``, in help order.
METRICS = ["eval_henhouse"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "eval", help="evaluate an estimated trajectory", description="Evaluate an estimated trajectory."
    )
    metrics = parser.add_subparsers(dest="metric", metavar="METRIC")
    metrics.required = True
    _register_relations(metrics)
    register_modules(metrics, METRICS)


def _register_relations(metrics: argparse._SubParsersAction) -> None:
    p = metrics.add_parser(
        "relations",
        help="relations metric of the Freiburg SLAM benchmark",
        description=(
            "Relative-motion errors of TRAJECTORY (TUM file) against the ground-truth RELATIONS file "
            "(t1 t2 x y z roll pitch yaw): mean ± std of translation (m) and rotation (deg)."
        ),
    )
    p.add_argument("trajectory", metavar="TRAJECTORY", help="estimated trajectory, TUM format")
    p.add_argument("relations", metavar="RELATIONS", help="ground-truth relations file")
    p.add_argument(
        "--max-dt", type=real(gt=0.0), default=0.1, metavar="S",
        help="largest pose-to-relation time gap, s, above 0 (default 0.1)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run_relations)


def run_relations(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..evaluation.relations import evaluate_relations, read_relations
    from ..io.tum import read_tum

    traj = read_tum(args.trajectory)
    rel = read_relations(args.relations)
    res = evaluate_relations(traj, rel, max_dt=args.max_dt)
    if res.matched == 0:
        raise InputError(
            args.trajectory, f"no relation of {args.relations} has poses within {args.max_dt} s of both its stamps"
        )
    if args.json:
        out = {"trajectory": str(args.trajectory), "relations": str(args.relations), **res.as_dict()}
        print(json.dumps(out))
    else:
        print(f"relations:   {res.matched} of {res.total} matched (within {res.max_dt:g} s)")
        print(f"translation: {res.trans_mean:.4f} ± {res.trans_std:.4f} m")
        print(f"rotation:    {res.rot_mean_deg:.3f} ± {res.rot_std_deg:.3f} deg")
    return 0
