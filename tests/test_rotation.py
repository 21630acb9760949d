"""Rotations: quaternion <-> matrix, roll-pitch-yaw, slerp, and yaw <-> quaternion about z."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopslam.datasets.tf import Transform
from coopslam.rotation import (
    matrix_to_quat,
    quat_slerp,
    quat_to_matrix,
    quaternion_to_yaw,
    rpy_to_matrix,
    yaw_to_quaternion,
)


def rpy_quat(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def test_quaternion_matrix_matches_rpy_and_round_trips():
    for rpy in [(0, 0, 0), (0.1, -0.4, 2.0), (math.pi, 0, 0.3), (0, math.pi / 2 - 1e-3, -1)]:
        r = quat_to_matrix(rpy_quat(*rpy))
        np.testing.assert_allclose(r, rpy_to_matrix(*rpy), atol=1e-12)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(r)), r, atol=1e-12)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)


def test_unnormalised_quaternion_is_normalised_and_zero_rejected():
    np.testing.assert_allclose(quat_to_matrix((0, 0, 2, 2)), quat_to_matrix(yaw_to_quaternion(math.pi / 2)),
                               atol=1e-12)
    with pytest.raises(ValueError):
        quat_to_matrix((0, 0, 0, 0))


def test_pitch_tilts_x_axis_down():
    # REP-103: positive pitch about y turns the x axis towards -z.
    t = Transform.from_quat((0, 0, 1.0), rpy_quat(0, math.radians(30), 0))
    p = t.apply([[2.0, 0.0, 0.0]])[0]
    np.testing.assert_allclose(p, [2 * math.cos(math.radians(30)), 0, 1.0 - 2 * math.sin(math.radians(30))], atol=1e-12)


def test_slerp_halfway_and_shortest_arc():
    q = quat_slerp(yaw_to_quaternion(0.0), yaw_to_quaternion(1.0), 0.5)
    np.testing.assert_allclose(quat_to_matrix(q), quat_to_matrix(yaw_to_quaternion(0.5)), atol=1e-12)
    # -q is the same rotation: interpolation must not take the long way round
    q2 = quat_slerp(yaw_to_quaternion(0.0), -yaw_to_quaternion(0.2), 0.5)
    np.testing.assert_allclose(quat_to_matrix(q2), quat_to_matrix(yaw_to_quaternion(0.1)), atol=1e-12)


def test_rpy_matrix_is_z_then_y_then_x():
    r = rpy_to_matrix(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    r = rpy_to_matrix(math.pi / 2, 0.0, math.pi / 2)  # roll first (about x), then yaw (about z)
    np.testing.assert_allclose(r @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)


def test_quaternion_helpers_agree():
    yaw = np.linspace(-3.1, 3.1, 13)
    np.testing.assert_allclose(quaternion_to_yaw(yaw_to_quaternion(yaw)), yaw, atol=1e-12)


def test_yaw_of_any_scale_and_of_a_tilted_rotation():
    assert quaternion_to_yaw([0.0, 0.0, 2.0, 2.0]) == pytest.approx(math.pi / 2)
    assert quaternion_to_yaw([0.0, 0.0, 1.0, 0.0]) == pytest.approx(math.pi)
    tilted = matrix_to_quat(rpy_to_matrix(0.2, -0.1, 1.3))  # the heading of the rotated x axis
    r = rpy_to_matrix(0.2, -0.1, 1.3)
    assert quaternion_to_yaw(tilted) == pytest.approx(math.atan2(r[1, 0], r[0, 0]), abs=1e-12)
    assert yaw_to_quaternion(np.zeros((2, 3))).shape == (2, 3, 4)
