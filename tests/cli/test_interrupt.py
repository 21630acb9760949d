"""A real SIGINT and SIGTERM sent to a real ``coopslam map`` while it maps: one line, ``coopslam map:
interrupted``, exit code 130 or 143, and the files of an earlier run in the same --out as they were."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coopslam import pipeline
from coopslam.cli.main import main
from coopslam.datasets.carmen import CarmenLog
from coopslam.rotation import yaw_to_quaternion

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

T0 = 1_600_000_000  # s: ROS reads a header stamp of 0 as "none"


def example_as_bag(path: Path) -> Path:
    """The bundled example log as a ROS 2 bag (LaserScan, Odometry, the laser's mount in /tf_static):
    a bag's reader knows its scan count, so progress lines show when the mapping has begun."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types

    def stamp(t: float):
        ns = int(round((T0 + t) * 1e9))
        return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), ns

    def quat(yaw: float):
        x, y, z, w = yaw_to_quaternion(yaw).tolist()
        return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def transform(t: float, parent: str, child: str, pose):
        st, _ = stamp(t)
        return T["geometry_msgs/msg/TransformStamped"](
            header=T["std_msgs/msg/Header"](stamp=st, frame_id=parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=float(pose[0]), y=float(pose[1]), z=0.0),
                rotation=quat(float(pose[2]))))

    scans = list(CarmenLog(pipeline.example_log()))
    vec0 = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_static = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_scan = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        mount = T["tf2_msgs/msg/TFMessage"](transforms=[transform(0.0, "base_link", "laser", scans[0].laser_offset)])
        w.write(c_static, stamp(0.0)[1], ts.serialize_cdr(mount, "tf2_msgs/msg/TFMessage"))
        for s in scans:
            st, ns = stamp(s.stamp)
            x, y, yaw = s.odom.tolist()
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                               orientation=quat(yaw))
            odom = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](stamp=st, frame_id="odom"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=vec0, angular=vec0), covariance=np.zeros(36)))
            w.write(c_odom, ns, ts.serialize_cdr(odom, "nav_msgs/msg/Odometry"))
            n = s.n_beams
            scan = T["sensor_msgs/msg/LaserScan"](
                header=T["std_msgs/msg/Header"](stamp=st, frame_id="laser"),
                angle_min=s.angle_min, angle_max=s.angle_min + s.angle_increment * (n - 1),
                angle_increment=s.angle_increment, time_increment=0.0, scan_time=0.5,
                range_min=0.05, range_max=s.range_max, ranges=s.ranges.astype(np.float32),
                intensities=np.zeros(0, dtype=np.float32))
            w.write(c_scan, ns + 1, ts.serialize_cdr(scan, "sensor_msgs/msg/LaserScan"))
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return example_as_bag(tmp_path_factory.mktemp("bag") / "example")


@pytest.fixture(scope="module")
def earlier_run(tmp_path_factory, bag) -> Path:
    """A finished run's folder, to map into again."""
    out = tmp_path_factory.mktemp("earlier") / "out"
    assert main(["map", str(bag), "--out", str(out), "--preset", "gmapping", "--particles", "2", "-q"]) == 0
    return out


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_mapping_gives_one_line_and_keeps_the_earlier_run(tmp_path, bag, earlier_run, sig):
    out = tmp_path / "out"
    shutil.copytree(earlier_run, out)
    before = snapshot(out)
    assert {"map.pgm", "map.yaml", "trajectory.tum", "report.json"} <= before.keys()
    # the improved preset with its 30 particles: the whole run takes many times as long as its first
    # tenth, so the signal lands while the filter is inside its numba kernels
    p = subprocess.Popen([sys.executable, "-m", "coopslam", "map", str(bag), "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONWARNINGS": "ignore"})
    lines = []
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline:
            line = p.stderr.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
            if line.startswith("mapping:"):  # "mapping:  10% (16/158 scans)...": the filter is at work
                break
        assert lines and lines[-1].startswith("mapping:"), f"no progress line before the end: {lines}"
        p.send_signal(sig)
        _, rest = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    lines += rest.splitlines()
    told = [ln for ln in lines if not ln.startswith("mapping:")]
    assert p.returncode == 128 + sig, lines
    assert told == ["coopslam map: interrupted"], lines
    assert snapshot(out) == before  # the same names (no temporaries left) and the same bytes


def test_the_command_handles_signals_before_the_heavy_imports():
    """``import coopslam`` loads neither numba nor pydantic: the command's handlers are in place before
    the seconds those take (a Ctrl-C then is one line too)."""
    code = "import sys, coopslam, coopslam.cli.main; print(sorted({'numba', 'pydantic'} & set(sys.modules)))"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[]", p.stdout + p.stderr
    from coopslam import Mapper, preset  # the names are still there, imported when first used

    assert callable(Mapper) and preset("gmapping").matcher.kind == "hillclimb"
