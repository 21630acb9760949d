import math

import numpy as np
import pytest

from rosbag_writing import rpy_quat

from coopslam.datasets.tf import TfBuffer, TfError, Transform
from coopslam.rotation import yaw_to_quaternion


def tilted_tree():
    tf = TfBuffer(tolerance=0.05)
    tf.set_static("base_footprint", "base_link", Transform.from_quat((0, 0, 0.1), (0, 0, 0, 1)))
    tf.set_static("base_link", "lidar_mount", Transform.from_quat((0.3, 0.0, 0.9), yaw_to_quaternion(math.pi / 2)))
    tf.set_static("lidar_mount", "lidar", Transform.from_quat((0.0, 0.0, 0.05), rpy_quat(0, math.radians(20), 0)))
    tf.add_dynamic("odom", "base_footprint", 10.0, (0, 0, 0), yaw_to_quaternion(0.0))
    tf.add_dynamic("odom", "base_footprint", 11.0, (1.0, 0, 0), yaw_to_quaternion(0.4))
    return tf


def test_chain_through_mount_with_tilt_hand_computed():
    tf = tilted_tree()
    t = tf.lookup("base_link", "lidar")
    # A point 1 m ahead of the lidar: pitched 20 deg down, then the mount turns it to +y (yaw 90 deg).
    p = t.apply([[1.0, 0.0, 0.0]])[0]
    c, s = math.cos(math.radians(20)), math.sin(math.radians(20))
    np.testing.assert_allclose(p, [0.3, c, 0.9 + 0.05 - s], atol=1e-12)
    # the reverse look-up is the inverse
    back = tf.lookup("lidar", "base_link").apply([p])[0]
    np.testing.assert_allclose(back, [1.0, 0.0, 0.0], atol=1e-12)
    assert math.isclose(t.tilt(), math.radians(20), abs_tol=1e-12)
    assert math.isclose(t.yaw(), math.pi / 2, abs_tol=1e-12)


def test_dynamic_link_interpolates_and_refuses_far_extrapolation():
    tf = tilted_tree()
    pose = tf.lookup("odom", "base_link", 10.5)
    np.testing.assert_allclose(pose.translation, [0.5, 0, 0.1], atol=1e-12)
    assert math.isclose(pose.yaw(), 0.2, abs_tol=1e-12)
    np.testing.assert_allclose(tf.lookup("odom", "base_link", 11.04).translation, [1.0, 0, 0.1], atol=1e-12)
    with pytest.raises(TfError, match="base_footprint"):
        tf.lookup("odom", "base_link", 12.0)


def test_sibling_frames_resolve_through_common_ancestor():
    tf = TfBuffer()
    tf.set_static("base_link", "laser_front", Transform.from_planar(0.5, 0, 0))
    tf.set_static("base_link", "laser_rear", Transform.from_planar(-0.5, 0, math.pi))
    t = tf.lookup("laser_front", "laser_rear")
    np.testing.assert_allclose(t.planar()[:2], [-1.0, 0.0], atol=1e-12)
    assert math.isclose(abs(t.yaw()), math.pi, abs_tol=1e-12)


def test_unknown_and_disconnected_frames():
    tf = tilted_tree()
    tf.set_static("world", "marker", Transform.identity())
    with pytest.raises(TfError, match="not in TF"):
        tf.lookup("base_link", "camera")
    with pytest.raises(TfError, match="not connected"):
        tf.lookup("base_link", "marker")
    assert not tf.can_transform("base_link", "marker")
    assert tf.can_transform("odom", "lidar")


def test_conflicts_second_parent_and_loops_are_refused():
    tf = tilted_tree()
    assert not tf.set_static("map", "base_link", Transform.identity())
    assert not tf.set_static("lidar", "base_footprint", Transform.identity())  # would close a loop
    assert not tf.add_dynamic("map", "base_footprint", 10.0, (0, 0, 0), (0, 0, 0, 1))
    assert tf.conflicts == 3
    assert tf.parent("base_link") == "base_footprint"


def test_leading_slash_frames_are_the_same_frame():
    tf = TfBuffer()
    tf.set_static("/base_link", "/laser", Transform.from_planar(1, 2, 0.5))
    np.testing.assert_allclose(tf.lookup("base_link", "laser").planar(), [1, 2, 0.5])


def test_out_of_order_dynamic_transforms_are_dropped():
    tf = TfBuffer()
    tf.add_dynamic("odom", "base", 2.0, (2, 0, 0), (0, 0, 0, 1))
    tf.add_dynamic("odom", "base", 1.0, (1, 0, 0), (0, 0, 0, 1))
    tf.add_dynamic("odom", "base", 3.0, (3, 0, 0), (0, 0, 0, 1))
    np.testing.assert_allclose(tf.history("base")[:, 0], [2.0, 3.0])
