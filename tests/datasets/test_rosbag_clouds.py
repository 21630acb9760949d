"""RosbagDataset on PointCloud2 and Livox CustomMsg bags: a lidar on a mount, pitched 20° down.

TF: base_footprint -> base_link (z 0.15) -> lidar_mount (x 0.3, z 0.8) -> lidar (z 0.1, pitch 20°), so
the lidar sits 1.05 m above the floor. Lidar-frame points and where they land, by hand (c = cos 20°,
s = sin 20°): (1, 0, 0) -> base (0.3 + c, 0, 0.9 - s), 0.708 m above the floor: kept, bearing 0;
(2, 0, 0) -> 0.366 m above the floor: dropped (below 0.5 m); (0, 2, 0) -> (0.3, 2, 0.9), 1.05 m: kept;
(0, 0, 1) -> 1.99 m: dropped (above 1.8 m); (-1.5, 0, 0) -> (0.3 - 1.5c, 0, 0.9 + 1.5s), 1.56 m: kept,
bearing pi.
"""

import math

import numpy as np
import pytest
from rosbag_writing import STORAGES, Msgs, rpy_quat, write_bag

from coopslam.datasets.options import DatasetOptions
from coopslam.datasets.rosbag import RosbagDataset
from coopslam.errors import InputError

T0 = 1_650_000_000_000_000_000
MS = 1_000_000
C, S = math.cos(math.radians(20)), math.sin(math.radians(20))
LIDAR_PTS = np.array([[1.0, 0, 0], [2.0, 0, 0], [0, 2.0, 0], [0, 0, 1.0], [-1.5, 0, 0], [np.nan, 1.0, 1.0]])
EXPECTED = {0.0: 0.3 + C, math.atan2(2.0, 0.3): math.hypot(0.3, 2.0), math.pi: abs(0.3 - 1.5 * C)}
PC2 = "sensor_msgs/msg/PointCloud2"
LIVOX = "livox_ros_driver2/msg/CustomMsg"
TFM = "tf2_msgs/msg/TFMessage"
ODOM = "nav_msgs/msg/Odometry"


def static_tf(m):
    return (
        "/tf_static",
        TFM,
        T0,
        m.tf(
            m.transform(T0, "base_footprint", "base_link", (0, 0, 0.15), (0, 0, 0, 1)),
            m.transform(T0, "base_link", "lidar_mount", (0.3, 0, 0.8), (0, 0, 0, 1)),
            m.transform(T0, "lidar_mount", "lidar", (0, 0, 0.1), rpy_quat(0, math.radians(20), 0)),
        ),
    )


def odometry(m, speed=0.0):
    return [
        ("/odom", ODOM, T0 + i * 50 * MS, m.odometry(T0 + i * 50 * MS, speed * i * 0.05, 0, 0, child="base_footprint"))
        for i in range(21)
    ]


def ouster_dtype():
    return np.dtype(
        {
            "names": ["x", "y", "z", "intensity", "t", "ring"],
            "formats": ["f4", "f4", "f4", "f4", "u4", "u2"],
            "offsets": [0, 4, 8, 16, 20, 24],
            "itemsize": 32,
        }
    )


def cloud(m, kind, t_ns, pts, offsets_ns):
    if kind == "livox":
        return ("/livox/lidar", LIVOX, t_ns, m.livox(t_ns, "lidar", pts, offsets_ns))
    a = np.zeros(len(pts), dtype=ouster_dtype())
    if len(pts):
        a["x"], a["y"], a["z"] = np.asarray(pts).T
        a["t"] = offsets_ns
    return ("/points", PC2, t_ns, m.pointcloud2(t_ns, "lidar", a))


def bin_of(scan, bearing):
    return int(round((bearing - scan.angle_min) / scan.angle_increment)) % scan.n_beams


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("kind", ["pc2", "livox"])
def test_tilted_lidar_projection_from_bag(tmp_path, storage, kind):
    m = Msgs(storage == "ros1")
    offs = np.arange(len(LIDAR_PTS)) * 1000
    msgs = [static_tf(m), *odometry(m)]
    msgs += [cloud(m, kind, T0 + (100 + 100 * k) * MS, LIDAR_PTS, offs) for k in range(3)]
    msgs.append(cloud(m, kind, T0 + 450 * MS, np.zeros((0, 3)), []))  # empty cloud
    bag = write_bag(tmp_path / "cloud", storage, sorted(msgs, key=lambda x: x[2]), m)
    for base in (None, "base_link"):
        ds = RosbagDataset(bag, DatasetOptions(base_frame=base))
        scans = list(ds)
        assert len(scans) == 3
        s = scans[0]
        assert s.stamp == pytest.approx(T0 * 1e-9 + 0.1, abs=1e-6)
        assert s.n_beams == 720 and s.angle_min == -math.pi
        np.testing.assert_array_equal(s.laser_offset, np.zeros(3))
        hits = {bin_of(s, b): r for b, r in EXPECTED.items()}
        for b, r in hits.items():
            assert s.ranges[b] == pytest.approx(r, abs=1e-6)
        assert np.isinf(np.delete(s.ranges, list(hits))).all()
        np.testing.assert_allclose(s.odom, [0, 0, 0], atol=1e-12)
        notes = " | ".join(ds.stats.notes)
        assert "1 empty scans or clouds skipped" in notes
        assert "3 cloud points with non-finite coordinates dropped" in notes
        assert "base_footprint" not in notes  # the floor frame was found


def test_height_band_and_resolution_options(tmp_path):
    m = Msgs(False)
    msgs = [static_tf(m), *odometry(m), cloud(m, "pc2", T0 + 100 * MS, LIDAR_PTS, np.zeros(len(LIDAR_PTS)))]
    bag = write_bag(tmp_path / "cloud", "mcap", msgs, m)
    s = next(
        iter(
            RosbagDataset(bag, DatasetOptions(min_height=0.2, max_height=2.5, cloud_angular_resolution=math.radians(1)))
        )
    )
    assert s.n_beams == 360
    # now (2, 0, 0) at 0.366 m and (0, 0, 1) at 1.99 m are kept too; both fall in bin 0, where the
    # upward point, at (0.3 + s, 0, 1.99) in the base, is the nearest
    assert np.isfinite(s.ranges).sum() == 3
    assert s.ranges[bin_of(s, 0.0)] == pytest.approx(0.3 + S, abs=1e-6)
    assert s.ranges[bin_of(s, math.pi)] == pytest.approx(abs(0.3 - 1.5 * C), abs=1e-6)
    # band 1.2..2.5 m keeps (0, 0, 1) and (-1.5, 0, 0); range_max 1.0 m drops the latter (1.11 m)
    s = next(iter(RosbagDataset(bag, DatasetOptions(min_height=1.2, max_height=2.5, max_range=1.0))))
    assert s.range_max == 1.0
    finite = np.flatnonzero(np.isfinite(s.ranges))
    assert finite.tolist() == [bin_of(s, 0.0)] and s.ranges[finite[0]] == pytest.approx(0.3 + S, abs=1e-6)


def test_no_floor_frame_is_noted(tmp_path):
    m = Msgs(False)
    tfm = m.tf(
        m.transform(T0, "base_link", "lidar_mount", (0.3, 0, 0.95), (0, 0, 0, 1)),
        m.transform(T0, "lidar_mount", "lidar", (0, 0, 0.1), rpy_quat(0, math.radians(20), 0)),
    )
    odo = [
        ("/odom", ODOM, T0 + i * 50 * MS, m.odometry(T0 + i * 50 * MS, 0, 0, 0, child="base_link")) for i in range(5)
    ]
    msgs = [("/tf_static", TFM, T0, tfm), *odo, cloud(m, "livox", T0 + 100 * MS, LIDAR_PTS, np.zeros(len(LIDAR_PTS)))]
    ds = RosbagDataset(write_bag(tmp_path / "nofloor", "sqlite3", msgs, m))
    s = next(iter(ds))
    assert s.ranges[bin_of(s, 0.0)] == pytest.approx(0.3 + C, abs=1e-6)
    assert any("floor is taken as z = 0 of 'base_link'" in n for n in ds.stats.notes)


@pytest.mark.parametrize("kind", ["pc2", "livox"])
def test_deskew_with_odometry(tmp_path, kind):
    m = Msgs(kind == "livox")
    storage = "ros1" if kind == "livox" else "mcap"
    # the base drives forward at 1 m/s; the point ahead is measured 0.1 s after the stamp
    pts = np.array([[1.0, 0, 0], [0, 2.0, 0]])
    msgs = [static_tf(m), *odometry(m, speed=1.0), cloud(m, kind, T0 + 300 * MS, pts, [100 * MS, 0])]
    bag = write_bag(tmp_path / "moving", storage, sorted(msgs, key=lambda x: x[2]), m)
    plain = next(iter(RosbagDataset(bag)))
    ds = RosbagDataset(bag, DatasetOptions(deskew=True))
    fixed = next(iter(ds))
    assert plain.ranges[bin_of(plain, 0.0)] == pytest.approx(0.3 + C, abs=1e-6)
    assert fixed.ranges[bin_of(fixed, 0.0)] == pytest.approx(0.3 + C + 0.1, abs=1e-6)
    b = bin_of(fixed, math.atan2(2.0, 0.3))
    assert fixed.ranges[b] == pytest.approx(math.hypot(0.3, 2.0), abs=1e-6)  # measured at the stamp
    np.testing.assert_allclose(fixed.odom, [0.3, 0, 0], atol=1e-6)  # float stamps: ~0.2 us
    assert not any("de-skew" in n for n in ds.stats.notes)


def test_deskew_without_times_or_odometry_is_noted(tmp_path):
    m = Msgs(False)
    dt = np.dtype({"names": ["x", "y", "z"], "formats": ["f4"] * 3, "offsets": [0, 4, 8], "itemsize": 12})
    a = np.zeros(1, dtype=dt)
    a["x"], a["z"] = 1.0, 1.0
    msgs = [static_tf(m), *odometry(m), ("/points", PC2, T0 + 100 * MS, m.pointcloud2(T0 + 100 * MS, "lidar", a))]
    ds = RosbagDataset(write_bag(tmp_path / "notimes", "mcap", msgs, m), DatasetOptions(deskew=True))
    list(ds)
    assert any("no per-point time field" in n for n in ds.stats.notes)
    msgs = [static_tf(m), cloud(m, "livox", T0 + 100 * MS, LIDAR_PTS, np.zeros(len(LIDAR_PTS)))]
    ds = RosbagDataset(write_bag(tmp_path / "noodom", "mcap", msgs, m), DatasetOptions(deskew=True))
    scans = list(ds)
    assert scans[0].odom is None
    assert any("de-skew asked for, but the bag has no odometry" in n for n in ds.stats.notes)


def test_only_empty_clouds_is_an_error(tmp_path):
    m = Msgs(False)
    msgs = [
        static_tf(m),
        cloud(m, "pc2", T0 + 100 * MS, np.zeros((0, 3)), []),
        cloud(m, "pc2", T0 + 200 * MS, np.full((2, 3), np.nan), [0, 0]),
    ]
    with pytest.raises(InputError, match="no usable scans on /points.*2 empty scans or clouds skipped"):
        list(RosbagDataset(write_bag(tmp_path / "empty", "mcap", msgs, m)))
