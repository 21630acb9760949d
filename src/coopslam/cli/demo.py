"""``coopslam demo [--out DIR]``: the hen-house experiment, simulated, mapped with both presets (and the
improved one without its back end), measured."""

from __future__ import annotations

import argparse
import sys

from .arguments import integer

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="simulate the paper's hen house, map it with both presets (and the improved one with --no-loops), "
             "measure the maps (report.html)",
        description=(
            "Simulate the paper's hen house (98 m), map the log with --preset gmapping, --preset improved and "
            "--preset improved --no-loops, measure house length, aisle width and cage-row length on the maps and "
            "write the maps, a picture of them with the true outline, the tables and report.html into --out."
        ),
    )
    p.add_argument("--out", "-o", default="coopslam-demo", metavar="DIR", help="output folder (default coopslam-demo)")
    p.add_argument(
        "--size", choices=["paper", "small", "tiny"], default="paper",
        help="house: paper (98 m, default, a few minutes), small (20 m), tiny (10 m, seconds)",
    )
    p.add_argument("--seed", type=integer(ge=0), default=0, help="simulation seed, 0 or more (default 0)")
    p.add_argument("--particles", type=integer(ge=1), metavar="N", help="particles for every run (default: the presets')")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..demo.experiment import run_demo

    def say(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    res = run_demo(
        args.out,
        size=args.size,
        seed=args.seed,
        particles=args.particles,
        say=None if args.quiet else say,
        progress=not args.quiet,
    )
    for name, ev in res.evaluations.items():
        cells = ", ".join(
            f"{q.name} max |e| {q.max_abs_error:.3f} m" for q in ev.quantities
        )
        ate = f", ATE {ev.ate.rmse:.3f} m" if ev.ate is not None else ""
        print(f"{name}: {cells}{ate}")
    print(f"report: {res.files['report']}")
    return 0
