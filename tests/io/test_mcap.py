import math

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from coopslam.errors import OutputError
from coopslam.datasets.base import Frames
from coopslam.io.map_server import FREE, OCCUPIED, map_pixels
from coopslam.io.mcap import occupancy_grid_data, write_bag_out
from coopslam.mapping.image import MapImage
from coopslam.se2 import compose

T = 1_700_000_000.0


def tiny_map():
    occ = np.array([[0.0, 0.2, np.nan], [1.0, 0.504, 0.996]])  # row 0 = bottom
    return MapImage(occupancy=occ, resolution=0.05, origin=(-1.0, 2.0, 0.3))


def run_data(n=5):
    stamps = T + 0.1 * np.arange(n)
    odom = np.column_stack((0.1 * np.arange(n), np.zeros(n), 0.05 * np.arange(n)))
    correction = np.array([0.5, -0.2, 0.1])
    poses = compose(np.broadcast_to(correction, (n, 3)), odom)
    return stamps, poses, odom, correction


def read_back(path):
    out = {}
    with AnyReader([path]) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype), c))
    return out


def test_grid_data_is_trinary_as_the_pgm():
    m = tiny_map()
    np.testing.assert_array_equal(occupancy_grid_data(m), [0, -1, -1, 100, -1, 100])  # map_server's 0.65 / 0.196
    np.testing.assert_array_equal(occupancy_grid_data(m, 0.5, 0.25), [0, 0, -1, 100, 100, 100])
    pgm = map_pixels(m, 0.5, 0.25)[::-1].reshape(-1)  # bottom row first, as the grid
    expect = np.where(pgm == OCCUPIED, 100, np.where(pgm == FREE, 0, -1))
    np.testing.assert_array_equal(occupancy_grid_data(m, 0.5, 0.25), expect)


@pytest.mark.parametrize("name", ["run.mcap", "run_bag"])
def test_written_bag_reads_back(tmp_path, name):
    stamps, poses, odom, correction = run_data()
    out = write_bag_out(tmp_path / name, tiny_map(), stamps, poses, odom_poses=odom)
    assert out == tmp_path / name
    assert out.is_file() == name.endswith(".mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary left behind
    got = read_back(out)
    assert set(got) == {"/map", "/trajectory", "/tf"}
    ((t_map, grid, conn),) = got["/map"]
    assert t_map == round(T * 1e9)  # written at the start, so it shows during the whole replay
    assert grid.header.stamp.sec + 1e-9 * grid.header.stamp.nanosec == pytest.approx(stamps[-1], abs=1e-6)
    assert conn.msgtype == "nav_msgs/msg/OccupancyGrid"
    assert grid.header.frame_id == "map"
    assert (grid.info.width, grid.info.height) == (3, 2)
    assert grid.info.resolution == pytest.approx(0.05)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-1.0, 2.0)
    assert 2 * math.atan2(grid.info.origin.orientation.z, grid.info.origin.orientation.w) == pytest.approx(0.3)
    np.testing.assert_array_equal(grid.data, [0, -1, -1, 100, -1, 100])
    ((_, path, _),) = got["/trajectory"]
    assert len(path.poses) == 5
    for ps, s, p in zip(path.poses, stamps, poses):
        assert ps.header.stamp.sec + 1e-9 * ps.header.stamp.nanosec == pytest.approx(s, abs=1e-6)
        yaw = 2 * math.atan2(ps.pose.orientation.z, ps.pose.orientation.w)
        np.testing.assert_allclose([ps.pose.position.x, ps.pose.position.y, yaw], p, atol=1e-12)
    tfs = [(t, m.transforms[0]) for t, m, _ in got["/tf"]]
    assert len(tfs) == 10
    m2o = [tr for _, tr in tfs if tr.header.frame_id == "map"]
    o2b = [tr for _, tr in tfs if tr.header.frame_id == "odom"]
    assert len(m2o) == len(o2b) == 5 and all(tr.child_frame_id == "odom" for tr in m2o)
    for tr in m2o:  # map -> odom is the correction that turns odometry into the trajectory
        yaw = 2 * math.atan2(tr.transform.rotation.z, tr.transform.rotation.w)
        np.testing.assert_allclose([tr.transform.translation.x, tr.transform.translation.y, yaw], correction, atol=1e-9)
    assert [t for t, _ in tfs] == sorted(t for t, _ in tfs)
    qos = got["/map"][0][2].ext.offered_qos_profiles
    assert qos and qos[0].durability.name == "TRANSIENT_LOCAL"


def test_explicit_map_to_odom_over_time(tmp_path):
    stamps, poses, _, _ = run_data()
    m2o_t = [T, T + 0.25]
    m2o = [[0, 0, 0], [1.0, 2.0, 0.5]]
    got = read_back(write_bag_out(tmp_path / "x.mcap", tiny_map(), stamps, poses, m2o, map_to_odom_stamps=m2o_t))
    assert [tr.transforms[0].transform.translation.y for _, tr, _ in got["/tf"]] == [0.0, 2.0]


def test_existing_folder_and_bad_input(tmp_path):
    stamps, poses, _, _ = run_data()
    (tmp_path / "taken").mkdir()
    with pytest.raises(OutputError, match="exists already"):
        write_bag_out(tmp_path / "taken", tiny_map(), stamps, poses)
    target = tmp_path / "again.mcap"
    write_bag_out(target, tiny_map(), stamps, poses)
    write_bag_out(target, tiny_map(), stamps[:2], poses[:2])  # a file is replaced
    assert len(read_back(target)["/tf"]) == 2  # map -> base at each stamp
    with pytest.raises(ValueError, match="shape"):
        write_bag_out(tmp_path / "y.mcap", tiny_map(), stamps, poses[:3])
    with pytest.raises(ValueError, match="decrease"):
        write_bag_out(tmp_path / "y.mcap", tiny_map(), stamps[::-1], poses)
    (tmp_path / "plain_file").write_text("x")
    with pytest.raises(OutputError, match="cannot write bag"):
        write_bag_out(tmp_path / "plain_file" / "sub.mcap", tiny_map(), stamps, poses)


def _xyyaw(tr):
    t = tr.transform
    return [t.translation.x, t.translation.y, 2 * math.atan2(t.rotation.z, t.rotation.w)]


def test_frames_of_the_input_and_the_laser_mount(tmp_path):
    stamps, poses, odom, _ = run_data()
    frames = Frames(base="base_footprint", odom="wheel_odom", laser="front_laser")
    got = read_back(write_bag_out(tmp_path / "f.mcap", tiny_map(), stamps, poses, odom_poses=odom, frames=frames,
                                  laser_mount=(0.2, -0.1, 0.5)))
    pairs = {(m.transforms[0].header.frame_id, m.transforms[0].child_frame_id) for _, m, _ in got["/tf"]}
    assert pairs == {("map", "wheel_odom"), ("wheel_odom", "base_footprint")}
    ((t, static, conn),) = got["/tf_static"]
    assert t == round(T * 1e9) and conn.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
    (tr,) = static.transforms
    assert (tr.header.frame_id, tr.child_frame_id) == ("base_footprint", "front_laser")
    np.testing.assert_allclose(_xyyaw(tr), [0.2, -0.1, 0.5], atol=1e-12)
    # a laser that is the base frame (a cloud projected into it) has no mount to publish
    same = Frames(base="base_link", laser="base_link")
    assert "/tf_static" not in read_back(write_bag_out(tmp_path / "g.mcap", tiny_map(), stamps, poses,
                                                       frames=same, laser_mount=(0.0, 0.0, 0.0)))


def test_without_odometry_the_map_holds_the_base(tmp_path):
    stamps, poses, _, _ = run_data()
    got = read_back(write_bag_out(tmp_path / "l.mcap", tiny_map(), stamps, poses))
    trs = [m.transforms[0] for _, m, _ in got["/tf"]]
    assert {(tr.header.frame_id, tr.child_frame_id) for tr in trs} == {("map", "base_link")}
    np.testing.assert_allclose([_xyyaw(tr) for tr in trs], poses, atol=1e-12)


def test_scans_are_written_at_their_stamps_beside_the_transforms(tmp_path):
    from coopslam.types import Scan

    stamps, poses, odom, _ = run_data()
    scans = [Scan(stamp=float(t), ranges=np.array([1.0, 2.0, 0.0]), angle_min=-0.5, angle_increment=0.5,
                  range_min=0.1, range_max=4.0, odom=o) for t, o in zip(stamps, odom)]
    out = write_bag_out(tmp_path / "s.mcap", tiny_map(), stamps, poses, odom_poses=odom, scans=iter(scans))
    got = read_back(out)
    assert len(got["/scan"]) == 5
    t0, msg, conn = got["/scan"][2]
    assert conn.msgtype == "sensor_msgs/msg/LaserScan" and t0 == round(stamps[2] * 1e9)
    assert msg.header.frame_id == "laser"
    assert (msg.angle_min, msg.angle_max, msg.angle_increment) == pytest.approx((-0.5, 0.5, 0.5))
    np.testing.assert_allclose(msg.ranges, [1.0, 2.0, 0.0])
    with AnyReader([out]) as r:
        times = [t for _, t, _ in r.messages(connections=[c for c in r.connections if c.topic in ("/tf", "/scan")])]
    assert times == sorted(times) and len(times) == 15
