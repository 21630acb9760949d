"""Exceptions of coopslam. The CLI turns any :class:`CoopslamError` into one line and exit code 2."""

from __future__ import annotations

__all__ = ["CoopslamError", "InputError", "ConfigError", "OutputError", "ResourceError"]


class CoopslamError(Exception):
    """Base class of every error coopslam raises on purpose."""


class InputError(CoopslamError):
    """A log, bag or file that cannot be read. ``source`` names the file and, when known, the line."""

    def __init__(self, source: str, message: str, line: int | None = None) -> None:
        self.source = str(source)
        self.line = line
        self.message = message
        where = f"{self.source}:{line}" if line is not None else self.source
        super().__init__(f"{where}: {message}")


class ConfigError(CoopslamError):
    """An invalid configuration value or file."""


class OutputError(CoopslamError):
    """An output location that cannot be written."""


class ResourceError(CoopslamError):
    """A run that would need more memory than the machine has (say how much, before asking for it)."""
