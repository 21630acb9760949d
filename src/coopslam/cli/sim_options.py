"""What every ``coopslam simulate`` world's parameters come from: a size preset, a ``--params`` YAML
file whose sections go over it, then options that each override one field. Each world names its own
overrides (:mod:`coopslam.cli.house_options`, :mod:`coopslam.cli.simulate_building`)."""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence

__all__ = ["Override", "add_overrides", "params_from_args"]

# (option, section, field, type, metavar, help): the option overrides one field of a section.
Override = tuple[str, str, str, type, str, str]


def add_overrides(p: argparse.ArgumentParser, overrides: Iterable[Override]) -> None:
    """One option per override, None when not given (the preset's value stays)."""
    for opt, _, _, typ, metavar, text in overrides:
        p.add_argument(opt, type=typ, default=None, metavar=metavar, help=f"{text} (default: from the preset)")


def params_from_args(args: argparse.Namespace, model, overrides: Iterable[Sequence]):
    """``model.preset(args.size)``, with the ``--params`` file's sections merged over it (a section's
    keys one by one), then each override given; validated as ``model`` (a pydantic model with a
    ``preset`` class method). ``overrides``: entries that start (option, section, field).
    InputError for a file that cannot be read or is not a YAML mapping, ConfigError for a value the
    model rejects (its first error, with where)."""
    import yaml
    from pydantic import ValidationError

    from ..errors import ConfigError, InputError

    base = model.preset(args.size).model_dump()
    if args.params:
        try:
            with open(args.params, encoding="utf-8") as f:
                extra = yaml.safe_load(f) or {}
        except OSError as err:
            raise InputError(args.params, f"cannot read: {err.strerror or err}") from err
        except yaml.YAMLError as err:
            raise InputError(args.params, f"not YAML: {err}") from err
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
        return model.model_validate(base)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "parameters"
        raise ConfigError(f"{where}: {first['msg']}") from err
