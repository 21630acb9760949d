import importlib.util
import json
import math
from pathlib import Path

import pytest

from coopslam.cli.info import bag_options
from coopslam.cli.main import build_parser, main
from coopslam.rotation import yaw_to_quaternion
from tests.shared import DATA, needs_data

_spec = importlib.util.spec_from_file_location(
    "rosbag_writing", Path(__file__).resolve().parents[1] / "datasets" / "rosbag_writing.py"
)
rw = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rw)

T0 = 1_600_000_000_000_000_000
MS = 1_000_000
DEMO = DATA / "rosbag" / "laser_scan_matcher_demo.bag"


def small_bag(tmp_path, storage="mcap", two_scans=False):
    m = rw.Msgs(storage == "ros1")
    msgs = [
        (
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            T0,
            m.tf(m.transform(T0, "base_link", "laser", (0.25, 0, 0.2), yaw_to_quaternion(0.0))),
        )
    ]
    for i in range(11):
        t = T0 + i * 100 * MS
        msgs.append(("/odom", "nav_msgs/msg/Odometry", t, m.odometry(t, 0.1 * i, 0, 0)))
    for k in range(10):
        t = T0 + 50 * MS + k * 100 * MS
        msgs.append(("/scan", "sensor_msgs/msg/LaserScan", t, m.laserscan(t, "laser", [1.0, 2.0, 3.0])))
        if two_scans:
            msgs.append(("/scan2", "sensor_msgs/msg/LaserScan", t, m.laserscan(t, "laser", [1.0, 2.0, 3.0])))
    return rw.write_bag(tmp_path / "small", storage, sorted(msgs, key=lambda x: x[2]), m)


@pytest.mark.parametrize("storage", ["ros1", "mcap"])
def test_info_lists_topics_and_choices(tmp_path, capsys, storage):
    bag = small_bag(tmp_path, storage)
    assert main(["info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "duration:  1.00 s" in out
    assert "/odom" in out and "nav_msgs/msg/Odometry" in out and "11 msgs" in out
    assert "/scan" in out and "10 msgs" in out and "10.0 Hz" in out
    assert "scan topic: /scan (sensor_msgs/msg/LaserScan), frame laser" in out
    assert "base frame: base_link" in out
    assert "odometry: topic /odom" in out
    assert "laser mount in base: x 0.250 m" in out


def test_info_says_why_it_cannot_decide(tmp_path, capsys):
    bag = small_bag(tmp_path, two_scans=True)
    assert main(["info", str(bag)]) == 1
    out = capsys.readouterr().out
    assert "/scan2" in out
    assert "would use: cannot decide: several scan topics, choose one with --scan-topic" in out
    assert main(["info", str(bag), "--scan-topic", "/scan2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["plan"]["scan_topic"] == "/scan2"
    assert {t["name"]: t["count"] for t in doc["topics"]}["/scan"] == 10
    assert doc["duration"] == pytest.approx(1.0, abs=1e-6)


def test_info_on_unreadable_bag_exits_2(tmp_path, capsys):
    p = tmp_path / "broken.bag"
    p.write_bytes(b"not a bag at all")
    assert main(["info", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coopslam info: error:") and "broken.bag" in err
    assert main(["info", str(tmp_path / "missing.bag")]) == 2


@needs_data("rosbag/laser_scan_matcher_demo.bag")
def test_info_on_the_demo_bag_explains_the_index_problem(capsys):
    assert main(["info", str(DEMO)]) == 2
    err = capsys.readouterr().err
    assert "index" in err and "rosbag filter" in err


def test_bag_options_from_arguments():
    args = build_parser().parse_args(
        [
            "info",
            "x.bag",
            "--scan-topic",
            "/points",
            "--odom-topic",
            "tf",
            "--base-frame",
            "base_footprint",
            "--min-height",
            "0.4",
            "--max-height",
            "2",
            "--cloud-resolution",
            "0.25",
            "--deskew",
        ]
    )
    o = bag_options(args)
    assert (o.scan_topic, o.odom_topic, o.base_frame, o.min_height, o.max_height, o.deskew) == (
        "/points",
        "tf",
        "base_footprint",
        0.4,
        2.0,
        True,
    )
    assert o.cloud_angular_resolution == pytest.approx(math.radians(0.25))
    assert bag_options(build_parser().parse_args(["info", "x.bag"])).cloud_angular_resolution is None


def test_info_on_a_carmen_log(tmp_path, capsys):
    pytest.importorskip("coopslam.datasets.carmen")
    log = tmp_path / "tiny.clf"
    lines = [f"FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 {100 + k:.3f} host {100 + k:.3f}" for k in range(4)]
    log.write_text("\n".join(lines) + "\n")
    assert main(["info", str(log)]) == 0
    out = capsys.readouterr().out
    assert "scans:     4 (3 beams)" in out and "duration:  3.00 s" in out
