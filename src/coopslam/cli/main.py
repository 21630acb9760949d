"""The ``coopslam`` command. Each subcommand lives in its own module of this package with
``register(subparsers)``; heavy imports happen inside the command's ``run``. Any
:class:`~coopslam.errors.CoopslamError` becomes one line on stderr and exit code 2; Ctrl-C and SIGTERM
one line and 130 or 143 (:mod:`coopslam.cli.interrupts`)."""

from __future__ import annotations

import argparse
import sys

from ..errors import CoopslamError
from ..signals import signals_deferred
from . import register_modules
from .arguments import join_negative_values
from .interrupts import interrupted_by, signals_handled

# Subcommand modules, in help order. A module that is missing is skipped (optional parts).
COMMANDS = ["map", "eval", "info", "simulate", "measure", "demo"]


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="coopslam", description="2D occupancy-grid SLAM from LiDAR logs.")
    parser.add_argument("--version", action="version", version=f"coopslam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    register_modules(sub, COMMANDS)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = None
    with signals_handled() as signals:  # first: the imports take seconds
        try:
            with signals_deferred():
                # pydantic's core is Rust (pyo3): a KeyboardInterrupt inside its import prints a panic
                # report on stderr. Every command needs it (the configuration, the simulators' parameters)
                import pydantic  # noqa: F401
            args = build_parser().parse_args(join_negative_values(argv))
            command = args.command
            code = int(args.func(args) or 0)
            failure = None
        except BaseException as err:  # noqa: BLE001: sorted below; anything else is re-raised
            code, failure = 2, err
        signals.settle()
        name = "coopslam" if command is None else f"coopslam {command}"
        signum = interrupted_by(failure, signals)
        if signum is not None:
            print(f"{name}: interrupted", file=sys.stderr)
            return 128 + signum
        if isinstance(failure, CoopslamError):
            print(f"{name}: error: {failure}", file=sys.stderr)
        elif isinstance(failure, MemoryError):
            print(f"{name}: error: out of memory", file=sys.stderr)
        elif failure is not None:
            raise failure
    return code


if __name__ == "__main__":
    sys.exit(main())
