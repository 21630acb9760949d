"""The command line: one module per command (``register(subparsers)`` adds its parser)."""

from __future__ import annotations

import argparse
import importlib

__all__ = ["register_modules"]


def register_modules(subparsers: argparse._SubParsersAction, names: list[str]) -> None:
    """Each named module of this package adds its parser to ``subparsers``; a module that is not
    installed (a trimmed package) is left out, an import error inside one is raised."""
    for name in names:
        try:
            mod = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as err:
            if err.name == f"{__name__}.{name}":
                continue
            raise
        mod.register(subparsers)
