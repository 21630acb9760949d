"""The 3D hen house, the Mid-360 pattern, the bag writer, and the whole 3D path end to end (tiny house)."""

import numpy as np
import pytest

from coopslam import pipeline
from coopslam.config import preset
from coopslam.datasets.cloud import ros2_typestore
from coopslam.datasets.options import DatasetOptions
from coopslam.datasets.rosbag import RosbagDataset
from coopslam.evaluation.henhouse import evaluate_henhouse
from coopslam.evaluation.truth import read_truth
from coopslam.io.tum import read_tum
from coopslam.sim.bag3d import livox_cdr, simulate_henhouse_3d
from coopslam.sim.henhouse import Henhouse
from coopslam.sim.mid360 import Frame, Mid360Params, pattern
from coopslam.sim.params import SimulationParams
from coopslam.sim.world3d import House3DParams, extrude_henhouse

TINY = SimulationParams.preset("tiny")
LIDAR = Mid360Params(points_per_frame=3000)


@pytest.fixture(scope="module")
def house():
    h = Henhouse(TINY.layout)
    return h, extrude_henhouse(h, rng=np.random.default_rng(0))


def test_pattern_covers_the_field_of_view_and_fills_in_over_frames():
    p = Mid360Params(points_per_frame=4000)
    d, off, line = pattern(p, 0, 0.1)
    assert d.shape == (4000, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    el = np.rad2deg(np.arcsin(d[:, 2]))
    az = np.rad2deg(np.arctan2(d[:, 1], d[:, 0]))
    assert el.min() == pytest.approx(-7.0, abs=0.5) and el.max() == pytest.approx(52.0, abs=0.5)
    assert np.all(np.diff(off) > 0) and off[0] == 0.0 and off[-1] < p.frame_time
    assert set(np.unique(line)) == {0, 1, 2, 3}
    counts, _ = np.histogram(az, bins=36, range=(-180, 180))  # even round the turn
    assert counts.min() > 0.8 * counts.mean()
    counts, _ = np.histogram(el, bins=10, range=(-7, 52))  # even up the field of view
    assert counts.min() > 0.7 * counts.mean()

    def coverage(frames: int) -> float:
        dirs = np.vstack([pattern(p, k, 0.1)[0] for k in range(frames)])
        a = np.rad2deg(np.arctan2(dirs[:, 1], dirs[:, 0]))
        e = np.rad2deg(np.arcsin(dirs[:, 2]))
        h, _, _ = np.histogram2d(a, e, bins=(180, 30), range=((-180, 180), (-7, 52)))
        return float(np.mean(h > 0))

    one, ten = coverage(1), coverage(10)
    assert one < 0.7 and ten > 0.95  # non-repetitive: later frames fill the gaps
    again, _, _ = pattern(p, 1, 0.1)
    assert not np.allclose(again, d)


def test_ray_down_the_aisle_hits_the_end_wall_at_the_true_distance(house):
    h, w = house
    aisle = h.aisles[1]
    x0 = 1.0
    r = w.cast([x0, aisle.yc, 0.3], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], 40.0)
    assert r.ranges == pytest.approx([h.length - x0, x0], abs=1e-9)
    assert [w.kinds[k] for k in r.kind] == ["end_wall", "end_wall"]
    # Straight down: the floor; straight up: the roof; a rising ray in the aisle passes over the cages.
    r = w.cast([x0, aisle.yc, 0.3], [[0, 0, -1.0], [0, 0, 1.0]], 40.0)
    assert r.ranges == pytest.approx([0.3, House3DParams().roof_height - 0.3])
    assert [w.kinds[k] for k in r.kind] == ["floor", "roof"]


def test_cast_matches_the_reference_caster(house):
    h, w = house
    d, off, _ = pattern(LIDAR, 2, 0.5)
    a = h.aisles[1]
    o = np.column_stack((2.0 + 0.5 * off, np.full(len(off), a.yc), np.full(len(off), 0.3)))
    for time in (None, 3.0):
        fast = w.cast(o, d, 40.0, time=time, rng=np.random.default_rng(4))
        ref = w.cast_reference(o, d, 40.0, time=time, rng=np.random.default_rng(4))
        np.testing.assert_array_equal(fast.kind, ref.kind)
        np.testing.assert_allclose(fast.ranges, ref.ranges, rtol=0, atol=1e-12)
    assert {"cage_face", "tier_trough", "floor", "roof", "end_wall"} <= {w.kinds[k] for k in fast.kind}


def test_livox_bytes_match_the_typestore():
    ts = ros2_typestore()
    T = ts.types
    rng = np.random.default_rng(0)
    fr = Frame(rng.normal(size=(7, 3)).astype(np.float32), np.arange(7, dtype=np.uint32) * 999,
               np.arange(7, dtype=np.uint8), np.arange(7, dtype=np.uint8) % 4, 7)
    P = T["livox_ros_driver2/msg/CustomPoint"]
    msg = T["livox_ros_driver2/msg/CustomMsg"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=5), frame_id="lidar"),
        timebase=3_000_000_005, point_num=7, lidar_id=0, rsvd=np.zeros(3, np.uint8),
        points=[P(offset_time=int(o), x=float(p[0]), y=float(p[1]), z=float(p[2]), reflectivity=int(r), tag=0,
                  line=int(ln)) for p, o, r, ln in zip(fr.xyz, fr.offset_ns, fr.reflectivity, fr.line)],
    )
    want = bytes(ts.serialize_cdr(msg, "livox_ros_driver2/msg/CustomMsg"))
    assert livox_cdr(3_000_000_005, "lidar", 3_000_000_005, fr) == want


@pytest.mark.parametrize("fmt,storage", [("pointcloud2", "mcap"), ("livox", "sqlite3"), ("livox", "mcap"),
                                         ("pointcloud2", "sqlite3")])
def test_bag_reads_back_with_the_rosbag_dataset(tmp_path, fmt, storage):
    res = simulate_henhouse_3d(TINY, tmp_path, 0, fmt=fmt, storage=storage, frames=6, lidar=LIDAR)
    assert {p.name for p in tmp_path.iterdir()} == {"henhouse3d", "groundtruth.tum", "truth.yaml"}
    ds = RosbagDataset(res.bag, DatasetOptions(deskew=True))
    plan = ds.plan()
    assert (plan.scan_topic, plan.base_frame, plan.odometry) == ("/livox/lidar", "base_link", "topic /odom (odom -> base_link)")
    scans = list(ds)
    gt = read_tum(res.groundtruth)
    assert len(scans) == len(gt) == res.n_frames == 6
    np.testing.assert_allclose([s.stamp for s in scans], gt.stamps)
    np.testing.assert_allclose(scans[0].odom, 0.0, atol=1e-9)
    # The first scan (de-skewed: the robot drives on while the frame is taken) sees the end wall behind
    # the robot at the true distance from the base frame.
    truth = read_truth(res.truth)
    back = scans[0].ranges[0]
    assert back == pytest.approx(truth.lengths["near_cross_aisle"] / 2, abs=0.04)
    assert np.mean(np.isfinite(scans[0].ranges)) > 0.5
    assert 0.9 * 6 * LIDAR.points_per_frame < res.n_points <= 6 * LIDAR.points_per_frame


def test_same_seed_same_bag(tmp_path):
    a = simulate_henhouse_3d(TINY, tmp_path / "a", 0, frames=3, lidar=LIDAR)
    b = simulate_henhouse_3d(TINY, tmp_path / "b", 0, frames=3, lidar=LIDAR)
    ra = [s.ranges for s in RosbagDataset(a.bag)]
    rb = [s.ranges for s in RosbagDataset(b.bag)]
    np.testing.assert_array_equal(np.array(ra), np.array(rb))
    assert a.groundtruth.read_bytes() == b.groundtruth.read_bytes()
    assert a.truth.read_bytes() == b.truth.read_bytes()


def test_tiny_3d_bag_maps_and_measures_the_house(tmp_path):
    res = simulate_henhouse_3d(TINY, tmp_path, 0, lidar=LIDAR)
    cfg = preset("improved").updated({"filter": {"particles": 8}})
    m = pipeline.run(res.bag, None, cfg, options=pipeline.dataset_options(cfg, deskew=True))
    ev = evaluate_henhouse(read_truth(res.truth), m.map, m.trajectory, read_tum(res.groundtruth))
    assert ev.ate.rmse < 0.05
    for name, limit in (("house_length", 0.1), ("aisle_width", 0.05), ("row_length", 0.1)):
        q = ev.quantity(name)
        assert q.n_measured == len(q.lines) >= 4
        assert q.rmse < limit, (name, q.rmse)


def test_options_are_checked(tmp_path):
    from coopslam.errors import ConfigError

    with pytest.raises(ConfigError, match="format"):
        simulate_henhouse_3d(TINY, tmp_path, 0, fmt="ply", frames=1)
    with pytest.raises(ConfigError, match="does not fit"):
        simulate_henhouse_3d(TINY, tmp_path, 0, frames=1, lidar=Mid360Params(frame_time=1.0))


def test_3d_bag_is_taken_from_the_placed_path(tmp_path):
    # With the path placed off the grid (path.start_jitter), the clouds are taken from the same placed
    # poses as the truth file's: the first scan sees the near end wall and the side wall at the start's
    # true distances from them (house frame: end wall at x = 0, side wall at y = 0).
    data = TINY.model_dump()
    data["path"]["start_jitter"] = 0.05
    params = SimulationParams.model_validate(data)
    res = simulate_henhouse_3d(params, tmp_path, 1, frames=2, lidar=Mid360Params(points_per_frame=20000))
    x0, y0 = read_truth(res.truth).start_in_house[:2]
    scan = next(iter(RosbagDataset(res.bag, DatasetOptions(deskew=True))))
    n = scan.ranges.shape[0]
    back, right = scan.ranges[0], scan.ranges[n // 4]  # bearings -pi and -pi/2
    assert abs(y0 - TINY.layout.side_aisle_width / 2) > 0.03  # this seed's placement moved the start off the aisle's middle
    assert back == pytest.approx(x0, abs=0.02)
    assert right == pytest.approx(y0, abs=0.02)
