"""coopslam: 2D occupancy-grid SLAM (GMapping with point-to-line ICP and classified resampling).

``Mapper(config)`` maps a stream of scans (``add_scan``, ``map``, ``finish``); ``pipeline.run`` maps a
log file into an output folder; ``preset(name)`` and ``load_config(path)`` give configurations."""

from .config import Config, load_config, preset
from .mapper import Mapper, MappingResult

__version__ = "0.1.0"

__all__ = ["Mapper", "MappingResult", "Config", "preset", "load_config", "__version__"]
