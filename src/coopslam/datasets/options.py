"""What a caller may ask of a reader: the options every data source takes, each reader using those that
apply to its format."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DatasetOptions"]


@dataclass(frozen=True)
class DatasetOptions:
    """Options a reader may use; each reader ignores those that do not apply to its format.

    flaser_fov_steps: how a CARMEN FLASER line's 180 degrees spread over its n beams: "n-1"
      (first and last beam at -90/+90 degrees, increment pi/(n-1)), "n" (increment pi/n, centred) or
      "gmapping" (GMapping's: from -90 degrees, 1 degree steps for 180 or 181 beams, 0.5 for 360 or 361).
    max_range: metres; readings at or beyond it are no-hits. None: from the log (PARAM, message) or 80 m.
    scan_topic, odom_topic, base_frame: ROS bag selections (None: found automatically).
    min_height, max_height, cloud_angular_resolution, deskew: how a point cloud becomes a planar scan
      (:class:`~coopslam.datasets.cloud.CloudProjection`; None: its defaults).
    """

    flaser_fov_steps: str = "n-1"
    max_range: float | None = None
    scan_topic: str | None = None
    odom_topic: str | None = None
    base_frame: str | None = None
    min_height: float | None = None
    max_height: float | None = None
    cloud_angular_resolution: float | None = None
    deskew: bool = False
