"""Rows of numbers from a text file (a TUM trajectory, a relations file), every fault one line.

Blank lines and ``#`` comments are skipped, a UTF-8 byte-order mark at the start too; each row must
hold ``width`` finite numbers, separated by spaces (and, with ``commas``, commas).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

from ..errors import InputError

__all__ = ["numeric_rows"]


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def numeric_rows(path: str | Path, width: int, names: str, commas: bool = False) -> Iterator[tuple[int, list[float]]]:
    """(line number, values) for each data row of ``path``; ``names``: the fields, for the message
    when a row has another count."""
    src = str(path)
    try:
        f = open(path, "rb")  # noqa: SIM115
    except OSError as err:
        raise InputError(src, f"cannot open: {err.strerror or err}") from err
    with f:
        for lineno, raw in enumerate(f, start=1):
            try:
                text = raw.decode("utf-8-sig" if lineno == 1 else "utf-8").strip()  # a byte-order mark skipped
            except UnicodeDecodeError:
                raise InputError(src, "not a text file (undecodable bytes)", line=lineno) from None
            if not text or text.startswith("#"):
                continue
            fields = (text.replace(",", " ") if commas else text).split()
            if len(fields) != width:
                raise InputError(src, f"expected {width} fields '{names}', found {len(fields)}", line=lineno)
            try:
                values = [float(v) for v in fields]
            except ValueError:
                bad = next(v for v in fields if not _is_float(v))
                raise InputError(src, f"non-numeric value {bad[:40]!r}", line=lineno) from None
            if not all(math.isfinite(v) for v in values):
                raise InputError(src, "non-finite value", line=lineno)
            yield lineno, values
