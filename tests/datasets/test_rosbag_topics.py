"""The bag's topic and frame choices on their own: hand-built summaries and TF trees, no bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coopslam.datasets.options import DatasetOptions
from coopslam.datasets.rosbag.topics import (
    BagMotion,
    BagSummary,
    TopicSummary,
    choose_base_frame,
    choose_odometry_topic,
    choose_scan_topic,
    plan_reading,
)
from coopslam.datasets.tf import TfBuffer, Transform
from coopslam.errors import InputError

SCAN, ODOM = "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry"


def summary(*topics: tuple[str, str, int]) -> BagSummary:
    return BagSummary(Path("t.bag"), "ROS 1 bag", 0.0, 10.0, sum(t[2] for t in topics),
                      tuple(TopicSummary(*t) for t in topics))


def motion(tf: TfBuffer, odom_child: str | None = None, scan_frame: str = "laser", n_odom: int = 0) -> BagMotion:
    stamps = np.arange(n_odom, dtype=np.float64)
    return BagMotion(tf, stamps, np.zeros((n_odom, 3)), "odom" if n_odom else None, odom_child, n_odom, 0,
                     scan_frame)


def test_the_only_scan_topic_with_messages_is_chosen():
    s = summary(("/scan", SCAN, 10), ("/scan_empty", SCAN, 0), ("/odom", ODOM, 10))
    assert choose_scan_topic(s, DatasetOptions()).name == "/scan"
    assert choose_scan_topic(s, DatasetOptions(scan_topic="scan")).name == "/scan"  # the slash is optional


def test_scan_topic_choices_that_cannot_be_made_list_the_candidates():
    two = summary(("/front", SCAN, 10), ("/rear", SCAN, 10))
    with pytest.raises(InputError, match=r"several scan topics.*/front.*/rear"):
        choose_scan_topic(two, DatasetOptions())
    with pytest.raises(InputError, match="not a scan"):
        choose_scan_topic(summary(("/scan", SCAN, 1), ("/odom", ODOM, 1)), DatasetOptions(scan_topic="/odom"))
    with pytest.raises(InputError, match="no LaserScan"):
        choose_scan_topic(summary(("/odom", ODOM, 1)), DatasetOptions())


def test_odometry_topic_or_tf_or_none():
    s = summary(("/scan", SCAN, 10), ("/odom", ODOM, 10))
    assert choose_odometry_topic(s, DatasetOptions()) == "/odom"
    assert choose_odometry_topic(s, DatasetOptions(odom_topic="TF")) == "tf"
    assert choose_odometry_topic(summary(("/scan", SCAN, 10)), DatasetOptions()) is None
    with pytest.raises(InputError, match="several odometry topics"):
        choose_odometry_topic(summary(("/a", ODOM, 1), ("/b", ODOM, 1)), DatasetOptions())


def test_base_frame_is_the_odometry_child_else_the_child_of_odom_in_tf():
    tf = TfBuffer()
    tf.add_dynamic("odom", "base_footprint", 0.0, (0, 0, 0), (0, 0, 0, 1))
    tf.set_static("base_footprint", "base_link", Transform.identity())
    tf.set_static("base_link", "laser", Transform.identity())
    assert choose_base_frame(motion(tf, odom_child="base_link"), DatasetOptions(), "/odom", "t.bag")[0] == "base_link"
    assert choose_base_frame(motion(tf), DatasetOptions(), None, "t.bag")[0] == "base_footprint"
    assert choose_base_frame(motion(tf), DatasetOptions(base_frame="/base_link"), None, "t.bag")[0] == "base_link"
    with pytest.raises(InputError, match="not in the bag's TF"):
        choose_base_frame(motion(tf), DatasetOptions(base_frame="chassis"), None, "t.bag")


def test_plan_takes_the_laser_mount_and_the_odometry_from_tf():
    tf = TfBuffer()
    for t in (0.0, 1.0):
        tf.add_dynamic("odom", "base_link", t, (t, 0, 0), (0, 0, 0, 1))
    tf.set_static("base_link", "laser", Transform.from_planar(0.2, 0.0, 0.5, z=0.3))
    plan, track = plan_reading(motion(tf), TopicSummary("/scan", SCAN, 10), DatasetOptions(), None, "t.bag")
    assert plan.base_frame == "base_link" and plan.odometry == "tf odom -> base_link"
    np.testing.assert_allclose(plan.laser_offset, [0.2, 0.0, 0.5])
    np.testing.assert_allclose(track.at(0.5), [0.5, 0.0, 0.0])
    no_odom, none = plan_reading(motion(tf), TopicSummary("/scan", SCAN, 10), DatasetOptions(), "none", "t.bag")
    assert none is None and any("no odometry" in n for n in no_odom.notes)
