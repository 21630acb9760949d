"""The CARMEN log reader: a hand-made fixture, writer round trips, conventions, stats and bad input."""

from __future__ import annotations

import gzip
import itertools
import logging
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from coopslam.datasets.base import Dataset, open_dataset
from coopslam.datasets.carmen import CarmenLog
from coopslam.datasets.carmen_writer import CarmenWriter, format_flaser, format_odom, format_robotlaser1
from coopslam.datasets.options import DatasetOptions
from coopslam.errors import ConfigError, InputError

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "carmen"
from tests.shared import DATA as SHARED, needs_data
PI = math.pi


def write_log(path: Path, lines: list[str]) -> Path:
    text = "".join(line + "\n" for line in lines)
    if path.name.endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


def flaser(n: int, stamp: float, r: float = 1.0, odom=(0.0, 0.0, 0.0), laser=None) -> str:
    return format_flaser([r] * n, odom if laser is None else laser, odom, stamp)


# -- the hand-made fixture ------------------------------------------------------------------------


def test_tiny_fixture_scans_and_stats():
    log = CarmenLog(FIXTURES / "tiny.clf")
    assert isinstance(log, Dataset) and log.name == "tiny" and log.expected_scans == 3
    s1, s2, s3 = list(log)

    assert s1.stamp == 10.5 and s1.source == "tiny.clf:4"
    assert s1.n_beams == 3
    assert s1.angle_min == pytest.approx(-PI / 2) and s1.angle_increment == pytest.approx(PI / 2)
    assert s1.range_min == 0.0 and s1.range_max == 5.0  # from PARAM robot_front_laser_max
    np.testing.assert_array_equal(s1.odom, [0, 0, 0])
    np.testing.assert_allclose(s1.laser_offset, [0.1, 0, 0])  # odom⁻¹ ⊕ laser pose of the line
    np.testing.assert_array_equal(s1.valid_mask(), [True, True, False])

    assert s2.n_beams == 5 and s2.angle_increment == pytest.approx(PI / 4)
    assert s2.source == "tiny.clf:8"
    np.testing.assert_array_equal(s2.odom, [1, 0, 0])
    np.testing.assert_allclose(s2.laser_offset, [0.1, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(s2.ranges[[0, 1, 3, 4]], [1.0, 0.0, -1.0, 4.0])  # raw values kept
    assert np.isnan(s2.ranges[2])
    np.testing.assert_array_equal(s2.valid_mask(), [True, False, False, False, True])

    assert s3.n_beams == 5 and s3.stamp == 12.0
    assert s3.angle_min == -1.0 and s3.angle_increment == 0.5 and s3.range_max == 4.0
    np.testing.assert_allclose(s3.laser_offset, [0.2, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(s3.valid_mask(), [True, True, True, False, False])

    st = log.stats
    assert (st.lines, st.scans, st.odometry_messages, st.comments) == (10, 3, 2, 1)
    assert st.unknown_records == {"SYNC": 1, "TRUEPOS": 1}
    assert st.invalid_beams == 3  # 0, nan, -1
    assert st.max_range_beams == 3  # 5.0 of scan 1; 4 and 4.5 of the ROBOTLASER1
    assert st.skipped_backwards_stamps == st.skipped_duplicate_stamps == 0


def test_open_dataset_dispatches_to_carmen():
    ds = open_dataset(FIXTURES / "tiny.clf")
    assert isinstance(ds, CarmenLog)
    assert sum(1 for _ in ds) == 3


def test_stats_refilled_on_each_iteration():
    log = CarmenLog(FIXTURES / "tiny.clf")
    list(log)
    list(log)
    assert log.stats.scans == 3 and log.stats.odometry_messages == 2


def test_scan_ranges_are_read_only():
    scan = next(iter(CarmenLog(FIXTURES / "tiny.clf")))
    with pytest.raises(ValueError):
        scan.ranges[0] = 3.0


# -- angle conventions and ranges -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("steps", "n", "angle_min", "inc"),
    [
        ("n-1", 180, -PI / 2, PI / 179),
        ("n-1", 361, -PI / 2, PI / 360),
        ("n", 180, -PI / 2 + PI / 360, PI / 180),
        ("n", 3, -PI / 2 + PI / 6, PI / 3),
        ("gmapping", 180, -PI / 2, PI / 180),  # GMapping's CARMEN reader: -90 to +89 degrees
        ("gmapping", 181, -PI / 2, PI / 180),
        ("gmapping", 361, -PI / 2, PI / 360),
        ("gmapping", 91, -PI / 2, PI / 90),
    ],
)
def test_flaser_fov_conventions(tmp_path, steps, n, angle_min, inc):
    path = write_log(tmp_path / "a.clf", [flaser(n, 1.0)])
    (scan,) = list(CarmenLog(path, DatasetOptions(flaser_fov_steps=steps)))
    assert scan.angle_min == pytest.approx(angle_min)
    assert scan.angle_increment == pytest.approx(inc)
    a = scan.angles()
    if steps == "n-1" or (steps == "gmapping" and n % 2):
        assert a[-1] == pytest.approx(PI / 2)
    elif steps == "gmapping":
        assert a[-1] == pytest.approx(PI / 2 - PI / 180)
    else:
        assert a[0] + a[-1] == pytest.approx(0.0, abs=1e-12)  # centred


def test_bad_fov_option_is_a_config_error(tmp_path):
    path = write_log(tmp_path / "a.clf", [flaser(3, 1.0)])
    with pytest.raises(ConfigError):
        CarmenLog(path, DatasetOptions(flaser_fov_steps="n+1"))
    with pytest.raises(ConfigError):
        CarmenLog(path, DatasetOptions(max_range=-1.0))


def test_range_max_precedence(tmp_path):
    lines = [
        "PARAM robot_front_laser_max 50.0 h 0",
        flaser(4, 1.0),
        format_robotlaser1([1.0] * 4, (0, 0, 0), (0, 0, 0), 2.0, start_angle=-1, angular_resolution=0.5, maximum_range=30.0),
        format_robotlaser1([1.0] * 4, (0, 0, 0), (0, 0, 0), 3.0, start_angle=-1, angular_resolution=0.5, maximum_range=10.0),
    ]
    path = write_log(tmp_path / "a.clf", lines)
    assert [s.range_max for s in CarmenLog(path)] == [50.0, 30.0, 10.0]
    assert [s.range_max for s in CarmenLog(path, DatasetOptions(max_range=20.0))] == [20.0, 20.0, 10.0]
    path2 = write_log(tmp_path / "b.clf", [flaser(4, 1.0)])
    assert [s.range_max for s in CarmenLog(path2)] == [80.0]  # the default


def test_no_hit_readings_kept_raw_and_counted(tmp_path):
    ranges = [1.0, 0.0, -0.5, math.nan, math.inf, -math.inf, 80.0, 81.91, 79.99]
    path = write_log(tmp_path / "a.clf", [format_flaser(ranges, (0, 0, 0), (0, 0, 0), 1.0)])
    log = CarmenLog(path)
    (scan,) = list(log)
    np.testing.assert_array_equal(scan.ranges, np.array(ranges))
    np.testing.assert_array_equal(scan.valid_mask(), [True] + [False] * 7 + [True])
    assert log.stats.invalid_beams == 5  # 0, negative, nan, inf, -inf
    assert log.stats.max_range_beams == 2  # 80.0 and 81.91


# -- round trips through the writer ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["mixed.clf", "mixed.clf.gz", "mixed.log"])
def test_round_trip_mixed_beam_counts(tmp_path, name):
    rng = np.random.default_rng(4)
    written = []
    with CarmenWriter(tmp_path / name) as w:
        w.comment("mixed beam counts")
        for k, n in enumerate([180, 361, 90, 180, 541, 7]):
            stamp = 976052857.0 + 0.1 * k
            ranges = np.round(rng.uniform(0.1, 30.0, n), 3)
            odom = np.array([0.5 * k, -0.25 * k, 0.3 * k - 1.0])
            laser = odom + np.array([0.1 * math.cos(odom[2]), 0.1 * math.sin(odom[2]), 0.0])
            w.odom(odom, stamp - 0.01)
            if k % 2:
                w.write(format_flaser(ranges, laser, odom, stamp))
                geometry = (-PI / 2, PI / (n - 1), 80.0)
            else:
                res = 2 * PI / 3 / (n - 1)
                w.write(format_robotlaser1(ranges, laser, odom, stamp, start_angle=-PI / 3, angular_resolution=res,
                                           maximum_range=25.0, remissions=np.ones(k)))  # fmt: skip
                geometry = (-PI / 3, res, 25.0)
            written.append((stamp, ranges, odom, geometry))
    log = CarmenLog(tmp_path / name)
    scans = list(log)
    assert len(scans) == len(written) == log.stats.scans
    assert log.stats.odometry_messages == len(written)
    for scan, (stamp, ranges, odom, (amin, inc, rmax)) in zip(scans, written):
        assert scan.stamp == pytest.approx(stamp, abs=1e-6)
        np.testing.assert_array_equal(scan.ranges, ranges)
        np.testing.assert_allclose(scan.odom, odom, atol=1e-6)
        np.testing.assert_allclose(scan.laser_offset, [0.1, 0.0, 0.0], atol=1e-5)
        assert scan.angle_min == pytest.approx(amin, abs=1e-9)
        assert scan.angle_increment == pytest.approx(inc, abs=1e-9)
        assert scan.range_max == rmax


def test_gzip_found_by_magic_not_suffix(tmp_path):
    lines = [flaser(3, 1.0), flaser(3, 2.0)]
    text = "".join(line + "\n" for line in lines).encode()
    (tmp_path / "gz_named.clf").write_bytes(gzip.compress(text))
    (tmp_path / "plain_named.clf.gz").write_bytes(text)
    assert [s.stamp for s in CarmenLog(tmp_path / "gz_named.clf")] == [1.0, 2.0]
    assert [s.stamp for s in CarmenLog(tmp_path / "plain_named.clf.gz")] == [1.0, 2.0]


def test_crlf_and_blank_lines(tmp_path):
    path = tmp_path / "a.clf"
    path.write_bytes(("\r\n\r\n" + flaser(3, 1.0) + "\r\n   \r\n" + flaser(3, 2.0) + "\r\n").encode())
    assert [s.stamp for s in CarmenLog(path)] == [1.0, 2.0]


@pytest.mark.parametrize("gz", [False, True])
def test_a_byte_order_mark_at_the_start_is_skipped(tmp_path, gz):
    """An editor's UTF-8 byte-order mark before the first record, as CRLF line ends are accepted."""
    text = ("\ufeff" + flaser(3, 1.0) + "\r\n" + flaser(3, 2.0) + "\r\n").encode("utf-8")
    path = tmp_path / "bom.clf"
    path.write_bytes(gzip.compress(text) if gz else text)
    log = CarmenLog(path)
    assert [s.stamp for s in log] == [1.0, 2.0] and log.stats.unknown_records == {}
    assert log.expected_scans == 2  # the progress bar's total counts the first line too
    # elsewhere it is what it is: a malformed record name
    path.write_bytes((flaser(3, 1.0) + "\n\ufeff" + flaser(3, 2.0) + "\n").encode("utf-8"))
    with pytest.raises(InputError, match=r"bom\.clf:2"):
        list(CarmenLog(path))


# -- offsets, rear laser, odometry ----------------------------------------------------------------


def test_param_offsets_override_the_line(tmp_path):
    lines = [
        "PARAM robot_frontlaser_offset 0.25 h 0",
        "PARAM robot_rearlaser_offset -0.3 h 0",
        flaser(3, 1.0, odom=(1, 2, 0.5), laser=(1, 2, 0.5)),
        format_flaser([1.0] * 3, (1, 2, 0.5 + PI), (1, 2, 0.5), 2.0, rear=True),
    ]
    front, rear = list(CarmenLog(write_log(tmp_path / "a.clf", lines)))
    np.testing.assert_allclose(front.laser_offset, [0.25, 0.0, 0.0])
    np.testing.assert_allclose(rear.laser_offset, [-0.3, 0.0, -PI])  # the rear laser looks backwards


def test_rear_laser_offset_from_line_pose(tmp_path):
    odom = np.array([1.0, 2.0, 0.5])
    laser = np.array([1.0 - 0.2 * math.cos(0.5), 2.0 - 0.2 * math.sin(0.5), 0.5 + PI])  # 0.2 m behind, backwards
    path = write_log(tmp_path / "a.clf", [format_flaser([1.0] * 4, laser, odom, 1.0, rear=True)])
    (scan,) = list(CarmenLog(path))
    np.testing.assert_allclose(scan.laser_offset, [-0.2, 0.0, -PI], atol=1e-6)
    # the beam straight ahead of the rear laser hits behind the robot
    np.testing.assert_allclose(scan.points()[0], [-0.2 + 1.0 * math.cos(-PI / 2 - PI), 1.0 * math.sin(PI / 2)], atol=1e-6)


def test_laser_line_without_odometry_interpolates_odom_lines(tmp_path):
    nan3 = (math.nan,) * 3
    lines = [
        format_odom((0, 0, 3.0), 1.0),
        format_flaser([1.0] * 3, nan3, nan3, 1.25),
        format_flaser([1.0] * 3, (9, 9, 0), (9, 9, 0), 1.5),  # has its own odometry, must stay in order
        format_odom((1, 2, -3.0), 2.0),  # theta wraps through pi
        format_flaser([1.0] * 3, nan3, nan3, 2.5),  # after the last ODOM: held
    ]
    scans = list(CarmenLog(write_log(tmp_path / "a.clf", lines)))
    assert [s.stamp for s in scans] == [1.25, 1.5, 2.5]
    dtheta = (-3.0 + 2 * PI - 3.0) * 0.25
    np.testing.assert_allclose(scans[0].odom, [0.25, 0.5, 3.0 + dtheta], atol=1e-9)
    np.testing.assert_array_equal(scans[1].odom, [9, 9, 0])
    np.testing.assert_array_equal(scans[2].odom, [1, 2, -3.0])


def test_no_odometry_anywhere_gives_none(tmp_path):
    nan3 = (math.nan,) * 3
    scans = list(CarmenLog(write_log(tmp_path / "a.clf", [format_flaser([1.0] * 3, nan3, nan3, 1.0)])))
    assert scans[0].odom is None


def test_mit_style_log_without_odom_lines(tmp_path):
    lines = [flaser(361, 1.0 + k, odom=(k, 0, 0)) for k in range(3)]
    log = CarmenLog(write_log(tmp_path / "a.clf", lines))
    scans = list(log)
    assert log.stats.odometry_messages == 0
    assert [s.odom[0] for s in scans] == [0, 1, 2]


# -- out-of-order stamps --------------------------------------------------------------------------


def test_backwards_and_duplicate_stamps_skipped_with_one_warning(tmp_path, caplog):
    stamps = [1.0, 2.0, 2.0, 1.5, 3.0, 0.5, 3.0, 4.0]
    path = write_log(tmp_path / "a.clf", [flaser(3, t) for t in stamps])
    log = CarmenLog(path)
    with caplog.at_level(logging.WARNING, logger="coopslam.datasets"):
        scans = list(log)
    assert [s.stamp for s in scans] == [1.0, 2.0, 3.0, 4.0]
    assert [s.source for s in scans] == ["a.clf:1", "a.clf:2", "a.clf:5", "a.clf:8"]
    assert log.stats.skipped_backwards_stamps == 2
    assert log.stats.skipped_duplicate_stamps == 2
    records = [r for r in caplog.records if r.name == "coopslam.datasets"]
    assert len(records) == 1
    assert "2 scans with backwards and 2 with duplicate" in records[0].getMessage()
    assert log.stats.notes


def test_no_warning_for_ordered_log(caplog):
    with caplog.at_level(logging.WARNING, logger="coopslam.datasets"):
        list(CarmenLog(FIXTURES / "tiny.clf"))
    assert not caplog.records


# -- bad input ------------------------------------------------------------------------------------

GOOD = flaser(3, 1.0)
RL1 = format_robotlaser1([1.0] * 3, (0, 0, 0), (0, 0, 0), 9.0, start_angle=-1, angular_resolution=0.5, maximum_range=9)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ("FLASER 180 " + " ".join(["1.0"] * 179) + " 0 0 0 0 0 0 5.0 h 5.0", "180 readings announced"),
        ("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 5.0 h 5.0 extra", "found 15"),
        ("FLASER 3 1.0 abc 3.0 0 0 0 0 0 0 5.0 h 5.0", "non-numeric range 'abc'"),
        ("FLASER three 1.0 2.0 3.0 0 0 0 0 0 0 5.0 h 5.0", "not an integer"),
        ("FLASER -3 1.0", "negative"),
        ("FLASER", "line ends before"),
        ("FLASER 3 1.0 2.0 3.0 0 0 zero 0 0 0 5.0 h 5.0", "non-numeric pose value 'zero'"),
        ("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 five h 5.0", "non-numeric timestamp"),
        ("FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 nan h 5.0", "not finite"),
        ("FLASER 1 1.0 0 0 0 0 0 0 5.0 h 5.0", "at least 2"),
        ("ODOM 0 0 0 0 0 5.0 h 5.0", "10 fields expected"),
        ("ODOM 0 0 x 0 0 0 5.0 h 5.0", "non-numeric"),
        (" ".join(RL1.split()[:-4] + RL1.split()[-3:]), "fields expected"),
        (RL1.replace(" 3 1.000 1.000 1.000", " 4 1.000 1.000 1.000"), "remissions .* 4 readings announced"),
        (RL1.replace(" 3 1.000 1.000 1.000", " 2 1.000 1.000 1.000"), "remissions .* 2 readings announced"),
        (RL1.replace(" 1.000 0 0.000000", " 1.000 1 0.000000"), "and 1 remissions announced, so 28 fields expected, found 27"),
        (RL1.replace("ROBOTLASER1 0 -1", "ROBOTLASER1 0 left"), "non-numeric header"),
        ("PARAM robot_front_laser_max far h 0", "value of robot_front_laser_max"),
        ("PARAM robot_front_laser_max", "PARAM"),
        ("123 456 789", "not a record name"),
    ],
)
@pytest.mark.parametrize("gz", [False, True])
def test_malformed_line_names_file_and_line(tmp_path, bad, match, gz):
    path = write_log(tmp_path / ("a.clf.gz" if gz else "a.clf"), ["# header", GOOD, "", bad, flaser(3, 9.5)])
    with pytest.raises(InputError, match=match) as info:
        list(CarmenLog(path))
    assert info.value.line == 4
    assert info.value.source == str(path)
    assert str(info.value).startswith(f"{path}:4: ")


def test_errors_are_raised_lazily_while_streaming(tmp_path):
    path = write_log(tmp_path / "a.clf", [GOOD, "FLASER 3 oops"])
    it = iter(CarmenLog(path))
    assert next(it).stamp == 1.0
    with pytest.raises(InputError) as info:
        next(it)
    assert info.value.line == 2


def test_unknown_records_do_not_raise(tmp_path):
    lines = ["SYNC x h 0", "RAWLASER1 0 1 2 3", "NMEAGGA 1 2 3", "TRUEPOS 0 0 0 0 0 0 1 h 1", GOOD, "SYNC y h 2"]
    log = CarmenLog(write_log(tmp_path / "a.clf", lines))
    assert len(list(log)) == 1
    assert log.stats.unknown_records == {"SYNC": 2, "RAWLASER1": 1, "NMEAGGA": 1, "TRUEPOS": 1}


def test_truncated_gzip_names_file_and_last_line(tmp_path):
    lines = [flaser(180, 1.0 + 0.1 * k, r=1.0 + (k % 7)) for k in range(400)]
    full = gzip.compress("".join(line + "\n" for line in lines).encode())
    path = tmp_path / "cut.clf.gz"
    path.write_bytes(full[: len(full) // 2])
    seen = []
    with pytest.raises(InputError, match="truncated or corrupt gzip") as info:
        for scan in CarmenLog(path):
            seen.append(scan)
    assert info.value.source == str(path)
    assert info.value.line is not None and 0 < info.value.line < 400
    assert len(seen) <= info.value.line  # the scans read before the cut were delivered


def test_corrupt_gzip_body(tmp_path):
    full = bytearray(gzip.compress(("".join(flaser(3, 1.0 + k) + "\n" for k in range(50))).encode()))
    full[20:40] = b"\xff" * 20
    path = tmp_path / "bad.clf.gz"
    path.write_bytes(bytes(full))
    with pytest.raises(InputError, match="gzip") as info:
        list(CarmenLog(path))
    assert info.value.line == 0


@pytest.mark.parametrize(
    "lines",
    [[], ["# only comments", ""], ["ODOM 0 0 0 0 0 0 1.0 h 1.0", "PARAM robot_frontlaser_offset 0 h 0", "SYNC a h 1"]],
)
def test_log_without_scans(tmp_path, lines):
    path = write_log(tmp_path / "a.clf", lines)
    with pytest.raises(InputError, match="no laser scans in log") as info:
        list(CarmenLog(path))
    assert info.value.line is None and info.value.source == str(path)


@pytest.mark.parametrize(
    ("data", "line", "match"),
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", 1, "not a text file"),
        (b"# a\nFLASER\x00\x00\x003 1 2\n", 2, "not a text file .NUL"),
        (GOOD.encode() + b"\n# ok\n\xff\xfe\xfa garbage\n", 3, "undecodable"),
    ],
)
def test_not_a_text_file(tmp_path, data, line, match):
    path = tmp_path / "a.clf"
    path.write_bytes(data)
    with pytest.raises(InputError, match=match) as info:
        list(CarmenLog(path))
    assert info.value.line == line


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        CarmenLog(tmp_path / "nope.clf")


# -- streaming ------------------------------------------------------------------------------------


def test_memory_does_not_grow_with_log_length(tmp_path):
    def peak(n_scans: int) -> int:
        path = tmp_path / f"{n_scans}.clf.gz"
        with CarmenWriter(path) as w:
            for k in range(n_scans):
                w.odom((0.01 * k, 0, 0), 1.0 + 0.1 * k - 0.05)
                w.write(flaser(90, 1.0 + 0.1 * k, r=2.0, odom=(0.01 * k, 0, 0)))
        tracemalloc.start()
        try:
            count = sum(1 for _ in CarmenLog(path))
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
            assert count == n_scans

    small, large = peak(100), peak(1000)
    assert large < small * 1.5 + 200_000, (small, large)


# -- the benchmark logs (when the shared data is present: tests/shared.py) --------------------------------------------

needs_shared = needs_data("freiburg")


@pytest.mark.shared
@needs_shared
def test_intel_head():
    log = CarmenLog(SHARED / "freiburg" / "intel.clf.gz")
    assert log.name == "intel"
    scans = list(itertools.islice(log, 200))
    assert len(scans) == 200
    assert all(s.n_beams == 180 for s in scans)
    assert scans[0].angle_min == pytest.approx(-PI / 2) and scans[0].angle_increment == pytest.approx(PI / 179)
    assert scans[0].range_max == 80.0
    stamps = np.array([s.stamp for s in scans])
    assert stamps[0] == pytest.approx(976052857.337530, abs=1e-6)
    assert np.all(np.diff(stamps) > 0)
    odom = np.array([s.odom for s in scans])
    assert np.all(np.isfinite(odom))
    np.testing.assert_allclose(odom[0], [0.0, 0.0, -0.002458])
    assert np.max(np.hypot(*np.diff(odom[:, :2], axis=0).T)) < 0.5  # no jumps between scans
    assert np.all(np.abs(odom[:, 2]) <= PI)
    np.testing.assert_allclose(np.array([s.laser_offset for s in scans]), 0.0, atol=1e-9)
    assert log.stats.odometry_messages > 200


@pytest.mark.shared
@needs_shared
def test_mit_csail_streams_whole_log():
    log = CarmenLog(SHARED / "freiburg" / "mit-csail.clf.gz")
    assert log.expected_scans == 1988  # counted by a byte scan, before reading
    n = 0
    for scan in log:
        assert scan.n_beams == 361 and scan.odom is not None
        n += 1
    assert n == 1988 == log.stats.scans
    assert log.stats.odometry_messages == 0
    assert scan.angle_increment == pytest.approx(PI / 360)
    assert log.stats.max_range_beams > 0  # 81.91 m no-return readings


def test_expected_scans_counts_laser_lines_across_blocks(tmp_path, monkeypatch):
    import io

    from coopslam.datasets import carmen

    lines = ["# FLASER in a comment is not a line start", format_odom((0, 0, 0), 1.0)]
    lines += [flaser(4, 2.0 + k) for k in range(7)]
    lines += [format_robotlaser1([1.0] * 3, (0, 0, 0), (0, 0, 0), 20.0 + k, start_angle=-1.0,
                                 angular_resolution=0.5, maximum_range=5.0) for k in range(5)]
    plain = write_log(tmp_path / "a.clf", lines)
    packed = write_log(tmp_path / "a.clf.gz", lines)
    assert CarmenLog(plain).expected_scans == CarmenLog(packed).expected_scans == 12 == len(list(CarmenLog(plain)))
    data = plain.read_bytes()
    for block in (1, 5, 8, 13, 64):  # marks split across blocks are counted once
        monkeypatch.setattr(carmen, "_COUNT_BLOCK", block)
        assert carmen.count_scan_lines(io.BytesIO(data)) == 12
    (tmp_path / "bad.clf.gz").write_bytes(packed.read_bytes()[:40])
    assert CarmenLog(tmp_path / "bad.clf.gz").expected_scans is None  # the reader says why, when read
