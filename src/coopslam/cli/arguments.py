"""Option values every command parses alike: numbers that must be finite (NaN is not a number, whatever
its bounds say), integers within bounds, points ``X,Y``; and negative points after their option."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable

__all__ = ["real", "integer", "point", "join_negative_values"]


def _bounded(v: float, text: str, ge, gt, le, lt) -> None:
    for bound, ok, rel in ((ge, lambda b: v >= b, ">="), (gt, lambda b: v > b, ">"),
                           (le, lambda b: v <= b, "<="), (lt, lambda b: v < b, "<")):
        if bound is not None and not ok(bound):
            raise argparse.ArgumentTypeError(f"must be {rel} {bound:g}, got {text}")


def real(*, ge: float | None = None, gt: float | None = None, le: float | None = None,
         lt: float | None = None) -> Callable[[str], float]:
    """An argparse type: a finite float within the bounds given."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if math.isnan(v):
            raise argparse.ArgumentTypeError(f"not a number: {text!r}")
        if math.isinf(v):
            raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
        _bounded(v, text, ge, gt, le, lt)
        return v

    return parse


def integer(*, ge: int | None = None, le: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer within the bounds given."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        _bounded(v, text, ge, None, le, None)
        return v

    return parse


def point(text: str) -> tuple[float, float]:
    """An argparse type: ``X,Y`` in metres, both finite."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}")
    try:
        x, y = (real()(v.strip()) for v in parts)
    except argparse.ArgumentTypeError as err:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r} ({err})") from None
    return x, y


# a value that starts like a negative number and goes on with a comma: "-1.5,2"
_NEGATIVE_LIST = re.compile(r"-\.?\d[^,]*,")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--from -1.5,2`` as ``--from=-1.5,2``. argparse takes an argument that starts with '-' for an
    option unless it is a plain negative number ("-0.6"), so a negative point after its option read
    as a second option; joined, it is that option's value. Only values with a comma are joined: no
    option takes a list of numbers except the points, and no positional argument is one."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--":
            out.extend(argv[i:])
            break
        if (arg.startswith("--") and "=" not in arg and i + 1 < len(argv)
                and _NEGATIVE_LIST.match(argv[i + 1])):
            out.append(f"{arg}={argv[i + 1]}")
            i += 2
            continue
        out.append(arg)
        i += 1
    return out
