"""coopslam: 2D occupancy-grid SLAM (GMapping with point-to-line ICP and classified resampling)."""

__version__ = "0.1.0"
