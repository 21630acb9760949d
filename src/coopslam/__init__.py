"""coopslam: 2D occupancy-grid SLAM (GMapping with point-to-line ICP and classified resampling).

``Mapper(config)`` maps a stream of scans (``add_scan``, ``map``, ``finish``); ``pipeline.run`` maps a
log file into an output folder; ``preset(name)`` and ``load_config(path)`` give configurations."""

from importlib import import_module

__version__ = "0.1.0"

__all__ = ["Mapper", "MappingResult", "Config", "preset", "load_config", "__version__"]

# where each name lives: imported when first used, so that ``import coopslam`` (as the command does
# before anything else) loads neither numba nor pydantic, and the command handles Ctrl-C from the start
_HOMES = {"Config": "config", "load_config": "config", "preset": "config", "Mapper": "mapper",
          "MappingResult": "mapper"}


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
