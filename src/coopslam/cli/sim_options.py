"""What every ``coopslam simulate`` world's parameters come from: a size preset, a ``--params`` YAML
file whose sections go over it, then options that each override one field. Each world names its own
overrides (:mod:`coopslam.cli.house_options`, :mod:`coopslam.cli.simulate_building`)."""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence

from .arguments import integer, real

__all__ = ["Override", "add_overrides", "params_from_args"]

# (option, section, field, type, metavar, help): the option overrides one field of a section.
Override = tuple[str, str, str, type, str, str]


def add_overrides(p: argparse.ArgumentParser, overrides: Iterable[Override]) -> None:
    """One option per override, None when not given (the preset's value stays). A float must be a
    finite number, an int an integer; their bounds are the parameters' own."""
    for opt, _, _, typ, metavar, text in overrides:
        parse = real() if typ is float else integer() if typ is int else typ
        p.add_argument(opt, type=parse, default=None, metavar=metavar, help=f"{text} (default: from the preset)")


def params_from_args(args: argparse.Namespace, model, overrides: Iterable[Sequence]):
    """``model.preset(args.size)``, with the ``--params`` file's sections merged over it (a section's
    keys one by one), then each override given; validated as ``model`` (a pydantic model with a
    ``preset`` class method). ``overrides``: entries that start (option, section, field).
    InputError for a file that cannot be read or is not a YAML mapping, ConfigError for a value the
    model rejects (its first error, with where). Types are strict, as in a mapping configuration
    (:func:`coopslam.config.strict_json`): ``rows: true`` is refused, not read as 1."""
    from pydantic import ValidationError

    from ..config import strict_json
    from ..errors import ConfigError, InputError
    from ..yamlfile import read_yaml

    base = model.preset(args.size).model_dump()
    if args.params:
        extra = read_yaml(args.params) or {}
        if not isinstance(extra, dict):
            raise InputError(args.params, "expected a mapping of sections")
        for key, value in extra.items():
            if isinstance(value, dict) and isinstance(base.get(key), dict):
                base[key] = {**base[key], **value}
            else:
                base[key] = value
    for opt, section, name, *_ in overrides:
        value = getattr(args, opt[2:].replace("-", "_"))
        if value is not None:
            base[section][name] = value
    try:
        return model.model_validate_json(strict_json(base), strict=True)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "parameters"
        got = f" (got {first['input']!r})" if not isinstance(first.get("input"), dict) else ""
        raise ConfigError(f"{where}: {first['msg']}{got}") from err
