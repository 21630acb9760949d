"""ROS bags as a dataset: ROS 1 ``.bag`` and ROS 2 bags (a folder, ``.db3`` or ``.mcap``).

:mod:`.reader` opens a bag and reads its raw messages, :mod:`.topics` decides what to read (topics,
frames, odometry), :mod:`.dataset` converts the messages to scans (:class:`RosbagDataset`).
"""

from .dataset import DEFAULT_LASER_MAX_RANGE, RosbagDataset
from .topics import ODOM_HOLD, ODOMETRY_TYPE, SCAN_TYPES, TF_TYPES, BagPlan, BagSummary, TopicSummary, read_summary

__all__ = [
    "RosbagDataset",
    "BagSummary",
    "TopicSummary",
    "BagPlan",
    "read_summary",
    "SCAN_TYPES",
    "ODOMETRY_TYPE",
    "TF_TYPES",
    "ODOM_HOLD",
    "DEFAULT_LASER_MAX_RANGE",
]
