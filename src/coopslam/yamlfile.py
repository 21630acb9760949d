"""Reading a YAML file a person wrote (a configuration, a parameters file, a map's description), with
every way it can be wrong told in one line: a file that is not text, invalid YAML at
``file:line:column``, a file far too large to be one."""

from __future__ import annotations

from pathlib import Path

import yaml

from .errors import InputError

__all__ = ["read_yaml", "MAX_YAML_BYTES"]

MAX_YAML_BYTES = 16 << 20  # a configuration is kilobytes: more is some other file (or /dev/zero)


def read_yaml(path: str | Path, missing: str = "no such file"):
    """The document in ``path`` (None for an empty one). A UTF-8 byte-order mark is skipped. Raises
    InputError naming the file (and where in it) for a file that is missing (its message:
    ``missing``), unreadable, binary, not UTF-8, over :data:`MAX_YAML_BYTES` or not YAML."""
    path = Path(path)
    src = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
    except FileNotFoundError as err:
        raise InputError(src, missing) from err
    except OSError as err:
        raise InputError(src, f"cannot read: {err.strerror or err}") from err
    if len(data) > MAX_YAML_BYTES:
        raise InputError(src, f"over {MAX_YAML_BYTES >> 20} MiB: not a YAML file")
    if b"\0" in data:
        raise InputError(src, "not a text file (NUL byte)", line=data.count(b"\n", 0, data.index(b"\0")) + 1)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(src, "not a text file (undecodable bytes)", line=data.count(b"\n", 0, err.start) + 1) from err
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f"{src}:{mark.line + 1}:{mark.column + 1}" if mark is not None else src
        problem = " ".join(str(err.problem or err.context or "invalid").split())
        raise InputError(where, f"invalid YAML: {problem}") from err
    except yaml.YAMLError as err:
        raise InputError(src, f"invalid YAML: {' '.join(str(err).split())}") from err
