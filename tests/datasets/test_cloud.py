import math
import time

import numpy as np
import pytest
from rosbag_writing import Msgs, rpy_quat

from coopslam.datasets.options import DatasetOptions
from coopslam.datasets.cloud import (
    CloudProjection,
    decode_livox,
    decode_livox_raw,
    decode_pointcloud2,
    project_cloud,
)
from coopslam.datasets.tf import Transform
from coopslam.errors import ConfigError

T0 = 1_700_000_000_000_000_000  # ns, a wall-clock stamp


def bin_of(proj, bearing):
    return int(round((bearing + math.pi) / proj.angle_increment)) % proj.n_bins


# -- projection ---------------------------------------------------------------------------------------


def test_tilted_lidar_points_hand_computed():
    # Lidar 1.0 m above the floor, 0.2 m ahead of the base, pitched 30 deg down.
    ext = Transform.from_quat((0.2, 0.0, 1.0), rpy_quat(0, math.radians(30), 0))
    proj = CloudProjection(
        min_height=0.3, max_height=1.5, angular_resolution=math.radians(1), range_min=0.1, range_max=20
    )
    c = math.cos(math.radians(30))
    pts = np.array(
        [
            [1.0, 0.0, 0.0],  # -> (0.2 + c, 0, 0.5): in the band, bearing 0
            [2.0, 0.0, 0.0],  # -> (0.2 + 2c, 0, 0.0): the floor, dropped
            [0.0, 1.0, 0.0],  # -> (0.2, 1, 1.0): bearing atan2(1, 0.2)
            [0.0, 0.0, -1.0],  # -> (0.2 - s, 0, 1 - c) = (-0.3, 0, 0.134): below the band
        ]
    )
    r = project_cloud(pts, None, ext, proj)
    assert r.shape == (360,)
    assert math.isclose(r[bin_of(proj, 0.0)], 0.2 + c, rel_tol=1e-12)
    b = bin_of(proj, math.atan2(1.0, 0.2))
    assert math.isclose(r[b], math.hypot(0.2, 1.0), rel_tol=1e-12)
    assert np.isinf(np.delete(r, [bin_of(proj, 0.0), b])).all()


def test_upside_down_lidar_mirrors_bearings():
    ext = Transform.from_quat((0, 0, 1.0), rpy_quat(math.pi, 0, 0))
    proj = CloudProjection(min_height=0.5, max_height=1.5)
    r = project_cloud([[2.0, 1.0, 0.0]], None, ext, proj)  # y flips sign, z = -0 + 1 m
    assert math.isclose(r[bin_of(proj, math.atan2(-1.0, 2.0))], math.hypot(2, 1), rel_tol=1e-12)


def test_nearest_return_per_bin_range_limits_and_nan():
    proj = CloudProjection(min_height=-1, max_height=1, angular_resolution=math.radians(2), range_min=0.5, range_max=10)
    pts = np.array(
        [
            [3.0, 0.0, 0.0],
            [2.0, 0.01, 0.0],  # same bin, nearer: wins
            [0.2, 0.2, 0.0],  # inside range_min
            [0.0, -12.0, 0.0],  # beyond range_max
            [np.nan, 1.0, 0.0],
            [0.0, np.inf, 0.0],
        ]
    )
    r = project_cloud(pts, None, None, proj)
    assert math.isclose(r[bin_of(proj, 0.0)], math.hypot(2.0, 0.01), rel_tol=1e-12)
    assert np.isfinite(r).sum() == 1


def test_floor_height_shifts_the_band():
    proj = CloudProjection(min_height=0.5, max_height=1.0)
    pts = [[2.0, 0.0, 0.2]]  # 0.2 m above base_link
    assert np.isinf(project_cloud(pts, None, None, proj)).all()
    assert np.isfinite(project_cloud(pts, None, None, proj, floor_height=0.4)).sum() == 1


def test_bins_are_centred_on_beam_angles_and_wrap_at_pi():
    proj = CloudProjection(min_height=-1, max_height=1, angular_resolution=math.radians(1))
    inc = proj.angle_increment
    r = project_cloud([[math.cos(math.pi - 0.4 * inc), math.sin(math.pi - 0.4 * inc), 0.0]], None, None, proj)
    assert np.isfinite(r[0])  # bearing just below +pi rounds to the bin at -pi
    r = project_cloud([[math.cos(0.4 * inc), math.sin(0.4 * inc), 0.0]], None, None, proj)
    assert np.isfinite(r[proj.n_bins // 2])


def test_deskew_moves_points_to_the_stamp_pose():
    proj = CloudProjection(min_height=-1, max_height=1, angular_resolution=math.radians(1))
    # Base drives forward at 1 m/s; the point was seen 0.1 s before the stamp, 2 m ahead.
    motion = (np.array([-0.1, 0.0]), np.array([[-0.1, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    r = project_cloud([[2.0, 0.0, 0.0]], np.array([-0.1]), None, proj, motion=motion)
    assert math.isclose(r[bin_of(proj, 0.0)], 1.9, rel_tol=1e-12)
    # turning left at 1 rad/s: 0.1 s before the stamp the base was 0.1 rad to the right, so a point
    # then straight ahead is now at bearing -0.1 rad
    motion = (np.array([-0.1, 0.0]), np.array([[0.0, 0.0, -0.1], [0.0, 0.0, 0.0]]))
    r = project_cloud([[2.0, 0.0, 0.0]], np.array([-0.1]), None, proj, motion=motion)
    assert math.isclose(r[bin_of(proj, -0.1)], 2.0, rel_tol=1e-12)
    # without times nothing moves
    r = project_cloud([[2.0, 0.0, 0.0]], None, None, proj, motion=motion)
    assert math.isclose(r[bin_of(proj, 0.0)], 2.0, rel_tol=1e-12)


def test_projection_options_validated_and_from_dataset_options():
    with pytest.raises(ConfigError):
        CloudProjection(min_height=1.0, max_height=0.5)
    with pytest.raises(ConfigError):
        CloudProjection(angular_resolution=0.0)
    with pytest.raises(ConfigError):
        CloudProjection(range_min=5.0, range_max=4.0)
    p = CloudProjection.from_options(
        DatasetOptions(min_height=0.2, max_height=2.5, cloud_angular_resolution=math.radians(0.25), max_range=12.0)
    )
    assert (p.min_height, p.max_height, p.range_max, p.n_bins) == (0.2, 2.5, 12.0, 1440)
    d = CloudProjection.from_options(DatasetOptions())
    assert (d.min_height, d.max_height, d.n_bins) == (0.5, 1.8, 720)
    assert math.isclose(d.angle_increment * d.n_bins, 2 * math.pi)


def test_20k_point_cloud_projects_in_a_few_ms():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-15, 15, size=(20_000, 3))
    pts[:, 2] = rng.uniform(-1, 2, size=20_000)
    times = rng.uniform(0, 0.1, size=20_000)
    ext = Transform.from_quat((0.1, 0, 0.8), rpy_quat(0.02, 0.3, 0.1))
    motion = (np.array([0.0, 0.1]), np.array([[0, 0, 0], [0.1, 0.0, 0.05]]))
    best = math.inf
    for _ in range(5):
        t = time.perf_counter()
        project_cloud(pts, times, ext, None, motion=motion)
        best = min(best, time.perf_counter() - t)
    assert best < 0.02, f"{best * 1e3:.1f} ms"


# -- PointCloud2 layouts ------------------------------------------------------------------------------

XYZ = np.array([[1.0, 2.0, 0.5], [-3.0, 0.25, 1.0], [0.0, -4.0, 1.5], [5.0, 5.0, 0.75]])


def layout(fields, itemsize):
    names, formats, offsets = zip(*fields)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": itemsize})


def fill(dt, xyz, **extra):
    a = np.zeros(len(xyz), dtype=dt)
    a["x"], a["y"], a["z"] = xyz.T
    for k, v in extra.items():
        a[k] = v
    return a


@pytest.mark.parametrize("ros1", [True, False])
def test_pointcloud2_layouts(ros1):
    m = Msgs(ros1)
    stamp = T0 * 1e-9
    rel = np.array([0.0, 0.025, 0.05, 0.099])
    cases = {
        "xyz packed": (fill(layout([("x", "f4", 0), ("y", "f4", 4), ("z", "f4", 8)], 12), XYZ), None),
        "velodyne time f32": (
            fill(
                layout(
                    [
                        ("x", "f4", 0),
                        ("y", "f4", 4),
                        ("z", "f4", 8),
                        ("intensity", "f4", 16),
                        ("ring", "u2", 20),
                        ("time", "f4", 24),
                    ],
                    32,
                ),
                XYZ,
                time=rel,
                intensity=9,
            ),
            rel,
        ),
        "ouster t u32 ns": (
            fill(
                layout(
                    [
                        ("x", "f4", 0),
                        ("y", "f4", 4),
                        ("z", "f4", 8),
                        ("intensity", "f4", 16),
                        ("t", "u4", 20),
                        ("reflectivity", "u2", 24),
                        ("ring", "u1", 26),
                    ],
                    48,
                ),
                XYZ,
                t=(rel * 1e9).round(),
            ),
            rel,
        ),
        "hesai timestamp f64 abs s": (
            fill(
                layout(
                    [
                        ("x", "f4", 0),
                        ("y", "f4", 4),
                        ("z", "f4", 8),
                        ("intensity", "f4", 12),
                        ("timestamp", "f8", 16),
                        ("ring", "u2", 24),
                    ],
                    32,
                ),
                XYZ,
                timestamp=stamp + rel,
            ),
            rel,
        ),
        "livox2 timestamp f64 abs ns": (
            fill(
                layout(
                    [
                        ("x", "f4", 0),
                        ("y", "f4", 4),
                        ("z", "f4", 8),
                        ("intensity", "f4", 12),
                        ("tag", "u1", 16),
                        ("line", "u1", 17),
                        ("timestamp", "f8", 18),
                    ],
                    26,
                ),
                XYZ,
                timestamp=T0 + rel * 1e9,
            ),
            rel,
        ),
        "livox2 offset_time u32 ns": (
            fill(
                layout([("x", "f4", 0), ("y", "f4", 4), ("z", "f4", 8), ("offset_time", "u4", 12)], 16),
                XYZ,
                offset_time=(rel * 1e9).round(),
            ),
            rel,
        ),
        "xyz f64": (fill(layout([("x", "f8", 0), ("y", "f8", 8), ("z", "f8", 16)], 24), XYZ), None),
    }
    for name, (arr, want_t) in cases.items():
        for big in (False, True):
            msg = m.pointcloud2(T0, "lidar", arr, big_endian=big)
            raw = (
                m.ts.serialize_ros1(msg, "sensor_msgs/msg/PointCloud2")
                if ros1
                else m.ts.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")
            )
            back = (
                m.ts.deserialize_ros1(raw, "sensor_msgs/msg/PointCloud2")
                if ros1
                else m.ts.deserialize_cdr(raw, "sensor_msgs/msg/PointCloud2")
            )
            pts = decode_pointcloud2(back)
            np.testing.assert_allclose(pts.xyz, XYZ, atol=1e-6, err_msg=name)
            if want_t is None:
                assert pts.times is None, name
            else:
                np.testing.assert_allclose(pts.times, want_t, atol=2e-6, err_msg=name)


def test_pointcloud2_organised_with_row_padding_and_nan():
    m = Msgs(False)
    dt = layout([("x", "f4", 0), ("y", "f4", 4), ("z", "f4", 8)], 16)
    xyz = np.vstack([XYZ, [[np.nan, np.nan, np.nan], [1, 1, 1]]])  # 2 rows of 3
    msg = m.pointcloud2(T0, "lidar", fill(dt, xyz), height=2, row_pad=5)
    pts = decode_pointcloud2(msg)
    assert pts.dropped == 1
    np.testing.assert_allclose(pts.xyz, np.vstack([XYZ, [[1, 1, 1]]]), atol=1e-6)


def test_pointcloud2_empty_and_malformed():
    m = Msgs(False)
    dt = layout([("x", "f4", 0), ("y", "f4", 4), ("z", "f4", 8)], 12)
    assert len(decode_pointcloud2(m.pointcloud2(T0, "lidar", np.zeros(0, dtype=dt)))) == 0
    no_z = np.zeros(3, dtype=layout([("x", "f4", 0), ("y", "f4", 4)], 8))
    with pytest.raises(ValueError, match="no 'z' field"):
        decode_pointcloud2(m.pointcloud2(T0, "lidar", no_z))
    msg = m.pointcloud2(T0, "lidar", fill(dt, XYZ))
    short = type(msg)(**{**msg.__dict__, "data": msg.data[:20]})
    with pytest.raises(ValueError, match="data holds"):
        decode_pointcloud2(short)


# -- Livox CustomMsg ----------------------------------------------------------------------------------


@pytest.mark.parametrize("ros1", [True, False])
@pytest.mark.parametrize("frame", ["", "l", "livox_frame", "abc"])
@pytest.mark.parametrize("pkg", ["livox_ros_driver2", "livox_ros_driver"])
def test_livox_raw_fast_path_matches_typestore(ros1, frame, pkg):
    m = Msgs(ros1)
    typ = f"{pkg}/msg/CustomMsg"
    rng = np.random.default_rng(3)
    xyz = rng.uniform(-5, 5, size=(7, 3)).astype(np.float32)
    offs = np.arange(7) * 1_000_000
    msg = m.livox(T0, frame, xyz, offs, timebase=T0 - 5_000_000, pkg=pkg)
    raw = m.ts.serialize_ros1(msg, typ) if ros1 else m.ts.serialize_cdr(msg, typ)
    back = m.ts.deserialize_ros1(raw, typ) if ros1 else m.ts.deserialize_cdr(raw, typ)
    slow = decode_livox(back)
    fast = decode_livox_raw(raw, cdr=not ros1)
    assert fast is not None
    stamp_ns, fr, pts = fast
    assert stamp_ns == T0 and fr == frame
    np.testing.assert_array_equal(pts.xyz, slow.xyz)
    np.testing.assert_allclose(pts.times, slow.times, atol=1e-12)
    np.testing.assert_allclose(pts.times, (offs - 5_000_000) * 1e-9, atol=1e-12)
    np.testing.assert_allclose(pts.xyz, xyz.astype(np.float64))


def test_livox_raw_rejects_bytes_of_another_layout():
    assert decode_livox_raw(b"\x00\x01\x00\x00" + b"\x00" * 7, cdr=True) is None
    assert decode_livox_raw(b"", cdr=False) is None
    m = Msgs(False)
    raw = bytes(m.ts.serialize_cdr(m.livox(T0, "f", np.ones((3, 3)), [0, 1, 2]), "livox_ros_driver2/msg/CustomMsg"))
    assert decode_livox_raw(raw[:-30], cdr=True) is None


def test_livox_empty_message():
    m = Msgs(True)
    raw = m.ts.serialize_ros1(m.livox(T0, "f", np.zeros((0, 3)), []), "livox_ros_driver2/msg/CustomMsg")
    assert len(decode_livox_raw(raw, cdr=False)[2]) == 0


def test_projection_averages_the_returns_near_the_nearest():
    """Several noisy returns of one face in one bin give their mean range, not the nearest (which sits
    the noise too close); a return farther behind (through the mesh) is not averaged in."""
    from coopslam.datasets.cloud import CloudProjection, project_cloud

    rng = np.random.default_rng(0)
    face = 2.0 + 0.02 * rng.standard_normal(200)
    r = np.concatenate((face, [3.0]))  # one beam through the mesh, 1 m behind
    pts = np.column_stack((r, np.zeros_like(r), np.full_like(r, 1.0)))
    proj = CloudProjection()
    out = project_cloud(pts, projection=proj)
    k = int(np.argmin(out))
    inside = face[face <= face.min() + proj.cluster]
    assert out[k] == pytest.approx(inside.mean(), abs=1e-12)
    assert abs(out[k] - 2.0) < 0.01 < abs(face.min() - 2.0)
    nearest = project_cloud(pts, projection=CloudProjection(cluster=0.0))
    assert nearest[k] == pytest.approx(face.min())
