"""CARMEN line formatting and the writer: exact lines, field counts, plain/gzip files, Scan round trip."""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from coopslam.datasets.carmen import CarmenLog
from coopslam.datasets.carmen_writer import (
    CarmenWriter,
    format_comment,
    format_flaser,
    format_odom,
    format_param,
    format_robotlaser1,
)
from coopslam.types import Scan


def test_format_flaser_exact_line():
    line = format_flaser([1.0, 2.5, 80.0], (0.1, 0.0, 0.5), (0.0, 0.0, 0.5), 976052857.337284, hostname="h")
    assert line == (
        "FLASER 3 1.000 2.500 80.000 0.100000 0.000000 0.500000 0.000000 0.000000 0.500000 "
        "976052857.337284 h 976052857.337284"
    )
    assert len(line.split()) == 3 + 11


def test_format_flaser_rear_and_no_hits():
    line = format_flaser([math.nan, math.inf, 0.0], (0, 0, math.pi), (0, 0, 0), 1.0, rear=True, logger_stamp=2.0)
    toks = line.split()
    assert toks[0] == "RLASER"
    assert toks[2:5] == ["nan", "inf", "0.000"]
    assert toks[-1] == "2.000000"


def test_format_odom_and_param_exact():
    assert format_odom((1, -2, 0.25), 5.5, tv=0.3, hostname="bag") == (
        "ODOM 1.000000 -2.000000 0.250000 0.300000 0.000000 0.000000 5.500000 bag 5.500000"
    )
    assert format_param("robot_frontlaser_offset", 0.25, hostname="h") == "PARAM robot_frontlaser_offset 0.25 h 0.000000"
    assert format_param("robot_use_laser", "on", 3.0, hostname="h") == "PARAM robot_use_laser on h 3.000000"
    assert format_comment("a\nb") == "# a\n# b"


def test_format_robotlaser1_field_count_with_remissions():
    line = format_robotlaser1(
        [1.0, 2.0, 3.0, 4.0],
        (1.2, 0, 0),
        (1.0, 0, 0),
        7.0,
        start_angle=-1.0,
        angular_resolution=0.5,
        maximum_range=30.0,
        remissions=[0.1, 0.2],
    )
    toks = line.split()
    assert toks[0] == "ROBOTLASER1"
    assert toks[8] == "4" and toks[13] == "2"
    assert len(toks) == 9 + 4 + 1 + 2 + 14
    assert float(toks[3]) == pytest.approx(1.5)  # field of view defaults to (n - 1) * resolution
    assert float(toks[-3]) == 7.0


@pytest.mark.parametrize(
    "call",
    [
        lambda: format_flaser([1.0], (0, 0), (0, 0, 0), 0.0),
        lambda: format_flaser([], (0, 0, 0), (0, 0, 0), 0.0),
        lambda: format_flaser([[1.0, 2.0]], (0, 0, 0), (0, 0, 0), 0.0),
        lambda: format_odom((0, 0, 0), 0.0, hostname="two words"),
        lambda: format_param("bad name", 1.0),
    ],
)
def test_bad_arguments_raise_value_error(call):
    with pytest.raises(ValueError):
        call()


@pytest.mark.parametrize("name", ["log.clf", "log.clf.gz"])
def test_writer_plain_or_gzip_by_suffix(tmp_path, name):
    path = tmp_path / name
    with CarmenWriter(path) as w:
        w.comment("made by a test")
        w.param("robot_front_laser_max", 20.0)
        w.odom((0, 0, 0), 1.0)
        w.write(format_flaser([1.0, 2.0, 3.0], (0, 0, 0), (0, 0, 0), 1.5))
    assert w.lines == 4
    raw = path.read_bytes()
    assert (raw[:2] == b"\x1f\x8b") == name.endswith(".gz")
    text = gzip.decompress(raw).decode() if name.endswith(".gz") else raw.decode()
    assert text.splitlines()[0] == "# made by a test"
    assert text.endswith("\n")
    scans = list(CarmenLog(path))
    assert len(scans) == 1 and scans[0].range_max == 20.0


def test_write_scan_round_trip(tmp_path):
    ranges = np.array([0.5, 1.25, np.nan, 7.0, 29.999])
    scan = Scan(
        stamp=976052857.337284,
        ranges=ranges,
        angle_min=-2.0,
        angle_increment=0.01,
        range_min=0.0,
        range_max=30.0,
        odom=np.array([3.0, -1.0, 2.5]),
        laser_offset=np.array([0.2, -0.05, 0.1]),
    )
    path = tmp_path / "sim.clf"
    with CarmenWriter(path) as w:
        w.write_scan(scan)
        with pytest.raises(ValueError, match="robot pose"):
            w.write_scan(Scan(1.0, ranges, 0.0, 0.1, 0.0, 30.0, None))
    (back,) = list(CarmenLog(path))
    assert back.stamp == scan.stamp
    np.testing.assert_allclose(back.ranges, ranges, atol=5e-4, equal_nan=True)
    assert back.angle_min == pytest.approx(-2.0) and back.angle_increment == pytest.approx(0.01)
    assert back.range_max == 30.0
    np.testing.assert_allclose(back.odom, scan.odom, atol=1e-6)
    np.testing.assert_allclose(back.laser_offset, scan.laser_offset, atol=1e-5)


def test_write_outside_with_block_is_an_error(tmp_path):
    w = CarmenWriter(tmp_path / "x.clf")
    with pytest.raises(ValueError, match="not open"):
        w.write("ODOM")
