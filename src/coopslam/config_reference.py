"""The configuration reference (docs/CONFIG.md), generated from the pydantic models of :mod:`coopslam.config`.

    python -m coopslam.config_reference > docs/CONFIG.md

Every section and field: its type, default, allowed range and description (``Field(description=...)``),
and what each preset changes. ``tests/test_config_reference.py`` regenerates it and fails when the file
is stale.
"""

from __future__ import annotations

import sys
import types
import typing

import annotated_types as at
from pydantic import BaseModel

from .config import PRESETS, Config, preset

__all__ = ["reference_markdown", "COMMAND"]

COMMAND = "python -m coopslam.config_reference > docs/CONFIG.md"

_BOUNDS = ((at.Gt, "gt", ">"), (at.Ge, "ge", "≥"), (at.Lt, "lt", "<"), (at.Le, "le", "≤"))


def _type(annotation) -> str:
    """A field's type as a reader of the YAML sees it."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Literal:
        return " \\| ".join(f"`{a}`" for a in args)
    if origin in (typing.Union, types.UnionType):
        parts = [_type(a) for a in args if a is not type(None)]
        return " or ".join(parts) + (" or `null`" if type(None) in args else "")
    if origin is tuple:
        return "[" + ", ".join(_type(a) for a in args) + "]"
    return getattr(annotation, "__name__", str(annotation))


def _value(v) -> str:
    if v is None:
        return "`null`"
    if isinstance(v, bool):
        return f"`{str(v).lower()}`"
    if isinstance(v, (tuple, list)):
        return "`[" + ", ".join(str(x) for x in v) + "]`"
    return f"`{v}`"


def _allowed(field) -> str:
    out = []
    for item in field.metadata:
        for kind, attr, sign in _BOUNDS:
            if isinstance(item, kind):
                out.append(f"{sign} {getattr(item, attr)}")
    return ", ".join(out)


def _doc(model: type[BaseModel]) -> str:
    """The first paragraph of a section's docstring, on one line."""
    text = (model.__doc__ or "").strip()
    return " ".join(text.split("\n\n")[0].split()) if text else ""


def _sections() -> list[tuple[str, type[BaseModel]]]:
    return [(name, f.annotation) for name, f in Config.model_fields.items()
            if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel)]


def _preset_table() -> list[str]:
    names = list(PRESETS)
    keys = []
    for name in names:
        for section, values in PRESETS[name].items():
            if isinstance(values, dict):
                keys += [(section, k) for k in values if (section, k) not in keys]
    default = Config().model_dump()
    dumps = {name: preset(name).model_dump() for name in names}
    rows = ["| key | default | " + " | ".join(f"`{n}`" for n in names) + " |",
            "| --- | --- | " + " | ".join("---" for _ in names) + " |"]
    for section, k in keys:
        rows.append(f"| `{section}.{k}` | {_value(default[section][k])} | "
                    + " | ".join(_value(dumps[n][section][k]) for n in names) + " |")
    return rows


def reference_markdown() -> str:
    """docs/CONFIG.md, from the models."""
    out = [
        "# Configuration reference",
        "",
        f"<!-- Generated from src/coopslam/config.py by `{COMMAND}`; tests/test_config_reference.py "
        "fails when it is stale. -->",
        "",
        "A configuration is one YAML mapping of the sections below (unknown keys are refused). `coopslam map` "
        "writes the one it ran as `config.yaml` in its output folder, every key; `--config FILE` reads one, or "
        "any part of one, on top of the preset it names (`preset:`, default `improved`); the other flags of "
        "`coopslam map` set single keys. Precedence: the preset, then the file, then the flags; with `--preset` "
        "naming another preset than the file's, only what the file changes from its own preset is laid over "
        "`--preset` (see `coopslam map --help`). GMapping's parameter names: docs/GMAPPING.md.",
        "",
        "## Presets",
        "",
        "What each preset sets (`coopslam map --preset NAME`); every other key has its default.",
        "",
        *_preset_table(),
        "",
    ]
    top = Config.model_fields["preset"]
    head = f"`preset` ({_type(top.annotation)}, default {_value(top.default)}): {top.description}."
    out += ["## `preset`", "", head, ""]
    for name, model in _sections():
        out += [f"## `{name}`", ""]
        doc = _doc(model)
        if doc:
            out += [doc, ""]
        out += ["| key | type | default | allowed | description |", "| --- | --- | --- | --- | --- |"]
        for key, f in model.model_fields.items():
            desc = (f.description or "").replace("|", "\\|")
            out.append(f"| `{name}.{key}` | {_type(f.annotation)} | {_value(f.default)} | {_allowed(f)} | {desc} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    sys.stdout.write(reference_markdown())
