"""The ``coopslam`` command. Each subcommand lives in its own module of this package with
``register(subparsers)``; heavy imports happen inside the command's ``run``. Any
:class:`~coopslam.errors.CoopslamError` becomes one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import CoopslamError

# Subcommand modules, in help order. A module that is missing is skipped (optional parts).
COMMANDS = ["map", "eval", "info", "simulate", "measure", "demo"]


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="coopslam", description="2D occupancy-grid SLAM from LiDAR logs.")
    parser.add_argument("--version", action="version", version=f"coopslam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f".{name}", __package__)
        except ModuleNotFoundError as err:
            if err.name == f"{__package__}.{name}":
                continue
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CoopslamError as err:
        print(f"coopslam {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"coopslam {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print(f"coopslam {args.command}: error: out of memory", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
