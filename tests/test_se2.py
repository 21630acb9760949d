"""SE(2) pose math: compose / inverse / relative identities, point transforms, angle wrapping."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.se2 import as_pose, compose, inverse, relative, transform_points, wrap_angle


def random_poses(rng, n):
    return np.column_stack((rng.uniform(-10, 10, n), rng.uniform(-10, 10, n), rng.uniform(-np.pi, np.pi, n)))


def assert_pose_close(a, b, atol=1e-12):
    a, b = np.asarray(a), np.asarray(b)
    np.testing.assert_allclose(a[..., :2], b[..., :2], atol=atol)
    np.testing.assert_allclose(wrap_angle(a[..., 2] - b[..., 2]), 0.0, atol=atol)


def test_compose_by_hand():
    # one metre forward from (1, 2) facing +y lands at (1, 3); headings add
    assert_pose_close(compose([1.0, 2.0, np.pi / 2], [1.0, 0.0, 0.25]), [1.0, 3.0, np.pi / 2 + 0.25])
    assert_pose_close(compose([0.0, 0.0, np.pi], [1.0, 2.0, 0.0]), [-1.0, -2.0, np.pi])


def test_inverse_and_identity(rng):
    a = random_poses(rng, 100)
    assert_pose_close(compose(a, inverse(a)), np.zeros((100, 3)))
    assert_pose_close(compose(inverse(a), a), np.zeros((100, 3)))
    assert_pose_close(inverse(inverse(a)), a)
    assert_pose_close(compose(a, np.zeros(3)), a)
    assert_pose_close(compose(np.zeros(3), a), a)


def test_relative_undoes_compose(rng):
    a, b, c = random_poses(rng, 50), random_poses(rng, 50), random_poses(rng, 50)
    assert_pose_close(relative(a, compose(a, b)), b, atol=1e-11)
    assert_pose_close(compose(a, relative(a, b)), b, atol=1e-11)
    assert_pose_close(relative(a, a), np.zeros((50, 3)))
    assert_pose_close(compose(compose(a, b), c), compose(a, compose(b, c)), atol=1e-11)  # associative
    assert_pose_close(inverse(compose(a, b)), compose(inverse(b), inverse(a)), atol=1e-11)
    assert not np.allclose(compose(a, b), compose(b, a))  # but not commutative


def test_broadcasting_shapes(rng):
    a = random_poses(rng, 6)
    one = np.array([0.3, -0.2, 0.1])
    assert compose(a, one).shape == (6, 3)
    assert_pose_close(compose(one, a)[2], compose(one, a[2]))
    assert compose(a.reshape(2, 3, 3), a.reshape(2, 3, 3)).shape == (2, 3, 3)
    assert inverse(one).shape == (3,)


def test_transform_points_agrees_with_compose(rng):
    a, b = random_poses(rng, 1)[0], random_poses(rng, 1)[0]
    pts = rng.uniform(-3, 3, (20, 2))
    np.testing.assert_allclose(transform_points(compose(a, b), pts), transform_points(a, transform_points(b, pts)),
                               atol=1e-11)
    moved = compose(a, np.column_stack((pts, np.zeros(20))))[:, :2]
    np.testing.assert_allclose(transform_points(a, pts), moved, atol=1e-12)
    # rigid: distances kept
    d = np.linalg.norm(pts[1:] - pts[:-1], axis=1)
    t = transform_points(a, pts)
    np.testing.assert_allclose(np.linalg.norm(t[1:] - t[:-1], axis=1), d, atol=1e-12)


@pytest.mark.parametrize("a,want", [(0.0, 0.0), (np.pi, -np.pi), (-np.pi, -np.pi), (3 * np.pi, -np.pi),
                                    (2 * np.pi, 0.0), (-0.5, -0.5), (7.0, 7.0 - 2 * np.pi), (-7.0, -7.0 + 2 * np.pi)])
def test_wrap_angle_values(a, want):
    assert wrap_angle(a) == pytest.approx(want, abs=1e-12)


def test_wrap_angle_range_and_equivalence(rng):
    a = rng.uniform(-100, 100, 1000)
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    np.testing.assert_allclose(wrap_angle(w), w, atol=0)
    assert compose([0, 0, 3.0], [0, 0, 3.0])[2] == pytest.approx(6.0 - 2 * np.pi)  # compose wraps


def test_as_pose_copies():
    src = [1, 2, 3]
    p = as_pose(src)
    assert p.dtype == np.float64 and p.shape == (3,)
    arr = np.array([1.0, 2.0, 3.0])
    q = as_pose(arr)
    q[0] = 9.0
    assert arr[0] == 1.0
    with pytest.raises(ValueError):
        as_pose([1.0, 2.0])
