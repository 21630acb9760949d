"""RosbagDataset on LaserScan bags written with rosbags' writers (ROS 1, ROS 2 sqlite3 and mcap)."""

import logging
import math
import struct

import numpy as np
import pytest
from rosbag_writing import STORAGES, Msgs, rpy_quat, write_bag

from coopslam.datasets.base import Dataset, Frames, open_dataset
from coopslam.datasets.options import DatasetOptions
from coopslam.datasets.rosbag import RosbagDataset, read_summary
from coopslam.datasets.tf import Transform
from coopslam.errors import InputError
from coopslam.rotation import yaw_to_quaternion

T0 = 1_600_000_000_000_000_000
MS = 1_000_000
SCAN = "sensor_msgs/msg/LaserScan"
ODOM = "nav_msgs/msg/Odometry"
TFM = "tf2_msgs/msg/TFMessage"


def truth(t):
    """Odometry of base_footprint at t seconds after T0: linear, so interpolation is exact."""
    return np.array([1.0 * t, 0.5 * t, 0.2 * t])


def robot_messages(m: Msgs, *, odom_topic=True, tf_odom=True, static=True, scans=10, scan_topic="/scan", mount=None):
    out = []
    if static:
        out.append(
            (
                "/tf_static",
                TFM,
                T0,
                m.tf(
                    m.transform(T0, "base_footprint", "base_link", (0, 0, 0.1), (0, 0, 0, 1)),
                    m.transform(T0, "base_link", "laser", *(mount or ((0.2, 0.05, 0.4), yaw_to_quaternion(0.3)))),
                ),
            )
        )
    for i in range(11):
        t_ns = T0 + i * 100 * MS
        x, y, yaw = truth(i * 0.1)
        if odom_topic:
            out.append(("/odom", ODOM, t_ns, m.odometry(t_ns, x, y, yaw, child="base_footprint")))
        if tf_odom:
            out.append(("/tf", TFM, t_ns, m.tf(m.transform(t_ns, "odom", "base_footprint", (x, y, 0), yaw_to_quaternion(yaw)))))
    for k in range(scans):
        t_ns = T0 + 50 * MS + k * 100 * MS
        ranges = [1.0 + k, 2.0, 3.0, 4.0, 5.0 + k]
        out.append(
            (
                scan_topic,
                SCAN,
                t_ns + MS,
                m.laserscan(t_ns, "laser", ranges, angle_min=-1.0, angle_increment=0.5, range_max=20.0),
            )
        )
    return sorted(out, key=lambda x: x[2])


@pytest.fixture(params=STORAGES)
def storage(request):
    return request.param


def test_laser_scan_odometry_and_mount(tmp_path, storage):
    m = Msgs(storage == "ros1")
    bag = write_bag(tmp_path / "robot", storage, robot_messages(m), m)
    ds = open_dataset(bag)
    assert isinstance(ds, RosbagDataset) and isinstance(ds, Dataset)
    assert ds.expected_scans == 10  # from the bag's index, before reading
    scans = list(ds)
    assert len(scans) == 10
    plan = ds.plan()
    assert plan.base_frame == "base_footprint" and plan.scan_frame == "laser"
    assert plan.odometry.startswith("topic /odom")
    assert ds.frames == Frames(base="base_footprint", odom="odom", laser="laser")
    for k, s in enumerate(scans):
        t = 0.05 + 0.1 * k
        assert s.stamp == pytest.approx(T0 * 1e-9 + t, abs=1e-6)  # the header stamp, not the bag time
        np.testing.assert_allclose(s.ranges, [1.0 + k, 2, 3, 4, 5 + k])
        assert (s.angle_min, s.angle_increment, s.range_min, s.range_max) == pytest.approx((-1.0, 0.5, 0.1, 20.0))
        np.testing.assert_allclose(s.odom, truth(t), atol=1e-6)
        np.testing.assert_allclose(s.laser_offset, [0.2, 0.05, 0.3], atol=1e-12)
        assert s.source == f"{bag.name}:/scan#{k}"
    assert ds.stats.scans == 10 and ds.stats.odometry_messages == 11
    assert ds.stats.notes == []
    assert ds.stats.max_range_beams == 0 and ds.stats.invalid_beams == 0


def test_odometry_from_tf_when_there_is_no_odometry_topic(tmp_path, storage):
    m = Msgs(storage == "ros1")
    bag = write_bag(tmp_path / "tfodom", storage, robot_messages(m, odom_topic=False), m)
    ds = RosbagDataset(bag)
    scans = list(ds)
    assert ds.plan().odometry == "tf odom -> base_footprint"
    assert ds.plan().base_frame == "base_footprint"
    for k, s in enumerate(scans):
        np.testing.assert_allclose(s.odom, truth(0.05 + 0.1 * k), atol=1e-6)
        np.testing.assert_allclose(s.laser_offset, [0.2, 0.05, 0.3], atol=1e-12)


def test_no_odometry_at_all(tmp_path, storage):
    m = Msgs(storage == "ros1")
    bag = write_bag(tmp_path / "bare", storage, robot_messages(m, odom_topic=False, tf_odom=False, static=False), m)
    ds = RosbagDataset(bag)
    scans = list(ds)
    assert len(scans) == 10 and all(s.odom is None for s in scans)
    np.testing.assert_array_equal(scans[0].laser_offset, np.zeros(3))
    assert any("no odometry" in n for n in ds.stats.notes)
    assert any("laser frame" in n for n in ds.stats.notes)


def test_odom_topic_none_and_tf_choices(tmp_path):
    m = Msgs(False)
    bag = write_bag(tmp_path / "robot", "mcap", robot_messages(m), m)
    assert all(s.odom is None for s in RosbagDataset(bag, DatasetOptions(odom_topic="none")))
    ds = RosbagDataset(bag, DatasetOptions(odom_topic="tf"))
    np.testing.assert_allclose(next(iter(ds)).odom, truth(0.05), atol=1e-6)
    assert ds.plan().odometry.startswith("tf ")


def test_base_frame_option_moves_odometry_to_that_frame(tmp_path):
    m = Msgs(False)
    mount = ((0.2, 0.05, 0.4), yaw_to_quaternion(0.3))
    msgs = robot_messages(m, mount=mount)
    # put base_link 0.1 m ahead of base_footprint, so the choice matters
    msgs[0] = (
        "/tf_static",
        TFM,
        T0,
        m.tf(
            m.transform(T0, "base_footprint", "base_link", (0.1, 0, 0.1), (0, 0, 0, 1)),
            m.transform(T0, "base_link", "laser", *mount),
        ),
    )
    bag = write_bag(tmp_path / "robot", "sqlite3", msgs, m)
    s = next(iter(RosbagDataset(bag, DatasetOptions(base_frame="base_link"))))
    np.testing.assert_allclose(s.laser_offset, [0.2, 0.05, 0.3], atol=1e-12)
    x, y, yaw = truth(0.05)
    np.testing.assert_allclose(s.odom, [x + 0.1 * math.cos(yaw), y + 0.1 * math.sin(yaw), yaw], atol=1e-6)
    with pytest.raises(InputError, match="base frame 'chassis' is not in the bag's TF.*base_link"):
        list(RosbagDataset(bag, DatasetOptions(base_frame="chassis")))


def test_backwards_and_duplicate_stamps_nan_beams(tmp_path, storage, caplog):
    m = Msgs(storage == "ros1")
    msgs = [x for x in robot_messages(m) if x[0] != "/scan"]
    stamps = [100, 200, 150, 300, 300, 400]  # ms after T0: one backwards, one duplicate
    for i, ms in enumerate(stamps):
        ranges = [1.0, np.nan, 25.0, -1.0, np.inf] if i == 0 else [1.0, 2.0, 3.0, 4.0, 5.0]
        msgs.append(("/scan", SCAN, T0 + (500 + i) * MS, m.laserscan(T0 + ms * MS, "laser", ranges, range_max=20.0)))
    bag = write_bag(tmp_path / "jumpy", storage, sorted(msgs, key=lambda x: x[2]), m)
    ds = RosbagDataset(bag)
    with caplog.at_level(logging.WARNING, logger="coopslam.datasets"):
        scans = list(ds)
    assert [round((s.stamp - T0 * 1e-9) * 1000) for s in scans] == [100, 200, 300, 400]
    assert ds.stats.skipped_backwards_stamps == 1 and ds.stats.skipped_duplicate_stamps == 1
    assert ds.stats.invalid_beams == 2  # NaN and negative
    assert ds.stats.max_range_beams == 2  # 25 >= range_max and +inf
    assert np.isnan(scans[0].ranges[1])  # raw ranges are kept; Scan.valid_mask rejects them
    assert scans[0].valid_mask().tolist() == [True, False, False, False, False]
    assert "did not increase" in caplog.text


def test_upside_down_and_clockwise_lasers_keep_geometry(tmp_path):
    m = Msgs(False)
    for roll, inc in [(math.pi, 0.25), (0.0, -0.25), (math.pi, -0.25)]:
        mount_t, mount_q = (0.1, -0.2, 0.3), rpy_quat(roll, 0, 0.4)
        msgs = robot_messages(m, scans=0, mount=(mount_t, mount_q))
        ranges = [1.0, 2.0, 3.0, 4.0]
        msgs.append(
            (
                "/scan",
                SCAN,
                T0 + 60 * MS,
                m.laserscan(T0 + 60 * MS, "laser", ranges, angle_min=0.3, angle_increment=inc),
            )
        )
        bag = write_bag(tmp_path / f"flip{roll:.0f}{inc}", "mcap", msgs, m)
        s = next(iter(RosbagDataset(bag)))
        assert s.angle_increment > 0
        a = 0.3 + inc * np.arange(4)
        beams = np.column_stack((ranges * np.cos(a), ranges * np.sin(a), np.zeros(4)))
        want = Transform.from_quat(mount_t, mount_q).apply(beams)[:, :2]
        got = s.points()
        order = np.lexsort((got[:, 1], got[:, 0]))
        np.testing.assert_allclose(got[order], want[np.lexsort((want[:, 1], want[:, 0]))], atol=1e-6)


def test_scan_topic_choice_errors(tmp_path):
    m = Msgs(False)
    msgs = robot_messages(m) + robot_messages(m, scan_topic="/scan_rear", static=False, odom_topic=False, tf_odom=False)
    bag = write_bag(tmp_path / "two", "mcap", sorted(msgs, key=lambda x: x[2]), m)
    with pytest.raises(
        InputError, match=r"several scan topics.*--scan-topic.*/scan \(sensor_msgs/msg/LaserScan, 10 msgs\).*/scan_rear"
    ):
        RosbagDataset(bag)
    assert len(list(RosbagDataset(bag, DatasetOptions(scan_topic="scan_rear")))) == 10
    with pytest.raises(InputError, match="scan topic '/lidar' is not in the bag; scan topics: /scan"):
        RosbagDataset(bag, DatasetOptions(scan_topic="/lidar"))
    with pytest.raises(InputError, match="/odom is nav_msgs/msg/Odometry, not a scan"):
        RosbagDataset(bag, DatasetOptions(scan_topic="/odom"))
    with pytest.raises(InputError, match="odometry topic '/wheels' is not in the bag; odometry topics: /odom"):
        RosbagDataset(bag, DatasetOptions(scan_topic="/scan", odom_topic="/wheels"))


def test_no_scan_topic_and_ambiguous_odometry(tmp_path):
    m = Msgs(True)
    only_odom = [x for x in robot_messages(m) if x[0] != "/scan"]
    bag = write_bag(tmp_path / "noscan", "ros1", only_odom, m)
    with pytest.raises(InputError, match="no LaserScan, PointCloud2 or Livox CustomMsg topic.*topics: /odom"):
        RosbagDataset(bag)
    msgs = robot_messages(m) + [
        ("/odometry/filtered", ODOM, T0 + i * MS, m.odometry(T0 + i * MS, 0, 0, 0)) for i in range(3)
    ]
    bag = write_bag(tmp_path / "twoodom", "ros1", sorted(msgs, key=lambda x: x[2]), m)
    with pytest.raises(InputError, match="several odometry topics.*/odom.*/odometry/filtered"):
        RosbagDataset(bag)
    ds = RosbagDataset(bag, DatasetOptions(odom_topic="/odom"))
    assert len(list(ds)) == 10


def test_scans_outside_odometry_span_are_skipped(tmp_path):
    m = Msgs(False)
    msgs = robot_messages(m)
    msgs.append(("/scan", SCAN, T0 + 5000 * MS, m.laserscan(T0 + 5000 * MS, "laser", [1.0, 2.0])))
    bag = write_bag(tmp_path / "late", "mcap", msgs, m)
    ds = RosbagDataset(bag)
    assert len(list(ds)) == 10
    assert any("1 scans outside the odometry" in n for n in ds.stats.notes)


def patch_first_index_record(path):
    """Make the first IDXDATA record's stored data size wrong, as ROS C Turtle's rosbag did."""
    b = bytearray(path.read_bytes())
    pos = b.find(b"\x04\x00\x00\x00op=\x04")
    for start in range(pos - 64, pos):
        (hl,) = struct.unpack_from("<I", b, start)
        if start + 4 <= pos < start + 4 + hl <= len(b) and 30 < hl < 80:
            i, ok = start + 4, True
            while i < start + 4 + hl:
                (fl,) = struct.unpack_from("<I", b, i)
                ok &= b"=" in b[i + 4 : i + 4 + fl]
                i += 4 + fl
            if ok and i == start + 4 + hl:
                (dl,) = struct.unpack_from("<I", b, i)
                struct.pack_into("<I", b, i, dl + 8 * (dl // 12))
                path.write_bytes(bytes(b))
                return
    raise AssertionError("no IDXDATA record found")


def test_bag_with_rejected_index_gets_a_clear_error(tmp_path):
    m = Msgs(True)
    bag = write_bag(tmp_path / "old", "ros1", robot_messages(m), m)
    patch_first_index_record(bag)
    with pytest.raises(InputError, match=r"rosbags cannot read this bag.*index.*rosbag filter"):
        RosbagDataset(bag)


def test_not_a_bag(tmp_path):
    p = tmp_path / "junk.bag"
    p.write_bytes(b"#ROSBAG V1.2\nnothing")
    with pytest.raises(InputError, match="rosbags cannot read this bag"):
        open_dataset(p)
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(InputError, match="junk|empty|cannot read"):
        open_dataset(tmp_path / "empty.mcap")
    folder = tmp_path / "not_a_bag"
    folder.mkdir()
    with pytest.raises(InputError, match="not a ROS 2 bag folder"):
        open_dataset(folder)


def test_single_mcap_and_db3_files_and_summary(tmp_path):
    m = Msgs(False)
    for storage, suffix in [("mcap", ".mcap"), ("sqlite3", ".db3")]:
        folder = write_bag(tmp_path / storage, storage, robot_messages(m), m)
        (f,) = folder.glob(f"*{suffix}")
        assert len(list(open_dataset(f))) == 10
        s = read_summary(folder)
        assert {t.name: t.count for t in s.topics} == {"/odom": 11, "/scan": 10, "/tf": 11, "/tf_static": 1}
        assert s.duration == pytest.approx(1.0, abs=1e-6)
        assert storage in s.storage


def test_iterating_twice_gives_the_same_scans_and_fresh_stats(tmp_path):
    m = Msgs(True)
    bag = write_bag(tmp_path / "robot", "ros1", robot_messages(m), m)
    ds = RosbagDataset(bag)
    a, b = list(ds), list(ds)
    assert [s.stamp for s in a] == [s.stamp for s in b]
    assert ds.stats.scans == 10


def test_base_frame_fallbacks_without_odometry(tmp_path):
    m = Msgs(False)
    scan = ("/scan", SCAN, T0 + 60 * MS, m.laserscan(T0 + 60 * MS, "laser", [1.0, 2.0]))
    rigid = ("/tf_static", TFM, T0, m.tf(m.transform(T0, "chassis", "laser", (0.3, 0, 0.2), yaw_to_quaternion(0.1))))
    ds = RosbagDataset(write_bag(tmp_path / "rigid", "mcap", [rigid, scan], m))
    s = next(iter(ds))
    assert ds.plan().base_frame == "chassis"
    np.testing.assert_allclose(s.laser_offset, [0.3, 0, 0.1], atol=1e-12)
    assert any("root of the laser's rigid TF tree" in n for n in ds.stats.notes)
    moving = ("/tf", TFM, T0, m.tf(m.transform(T0, "world", "laser", (0, 0, 0), (0, 0, 0, 1))))
    with pytest.raises(InputError, match="choose --base-frame among: laser, world"):
        list(RosbagDataset(write_bag(tmp_path / "moving", "mcap", [moving, scan], m)))


def test_run_bag_takes_the_frames_mount_and_scans_of_the_bag(tmp_path):
    """coopslam map --bag-out --bag-scans over a bag: its frames, its laser mount, its scans again."""
    from types import SimpleNamespace

    from rosbags.highlevel import AnyReader

    from coopslam.config import Config
    from coopslam.io.mcap import write_run_bag
    from coopslam.mapping.image import MapImage
    from coopslam.types import Trajectory

    m = Msgs(False)
    ds = RosbagDataset(write_bag(tmp_path / "robot", "mcap", robot_messages(m), m))
    scans = list(ds)
    stamps = np.array([s.stamp for s in scans])
    odom = np.array([s.odom for s in scans])
    result = SimpleNamespace(config=Config(), map=MapImage(np.zeros((2, 2)), 0.05, (0.0, 0.0, 0.0)),
                             trajectory=Trajectory(stamps, odom), odometry=odom)
    out = write_run_bag(tmp_path / "run.mcap", result, ds, scans=True)
    with AnyReader([out]) as r:
        got = {}
        for c, _, raw in r.messages():
            got.setdefault(c.topic, []).append(r.deserialize(raw, c.msgtype))
    assert len(got["/scan"]) == 10 and {s.header.frame_id for s in got["/scan"]} == {"laser"}
    np.testing.assert_allclose(got["/scan"][3].ranges, scans[3].ranges)
    pairs = {(t.header.frame_id, t.child_frame_id) for msg in got["/tf"] for t in msg.transforms}
    assert pairs == {("map", "odom"), ("odom", "base_footprint")}
    (static,) = got["/tf_static"][0].transforms
    assert (static.header.frame_id, static.child_frame_id) == ("base_footprint", "laser")
    yaw = 2 * math.atan2(static.transform.rotation.z, static.transform.rotation.w)
    np.testing.assert_allclose([static.transform.translation.x, static.transform.translation.y, yaw],
                               [0.2, 0.05, 0.3], atol=1e-9)
    assert ds.stats.scans == 10  # read again, the same
