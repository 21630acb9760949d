"""TUM trajectory files: round trip, yaw from any quaternion, full-precision stamps, bad lines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopslam.errors import InputError, OutputError
from coopslam.io.tum import read_tum, write_tum
from coopslam.types import Trajectory


def test_round_trip_keeps_microsecond_stamps(tmp_path):
    rng = np.random.default_rng(1)
    stamps = 976052857.337284 + np.cumsum(rng.uniform(0.001, 0.2, 50))
    stamps = np.round(stamps, 6)
    poses = np.column_stack((rng.uniform(-50, 50, 50), rng.uniform(-50, 50, 50), rng.uniform(-math.pi, math.pi, 50)))
    write_tum(tmp_path / "t.tum", Trajectory(stamps, poses))
    back = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(back.stamps, stamps, rtol=0, atol=5e-7)
    np.testing.assert_allclose(back.poses[:, :2], poses[:, :2], atol=1e-8)
    np.testing.assert_allclose(np.cos(back.poses[:, 2] - poses[:, 2]), 1.0, atol=1e-12)
    assert back.stamps.dtype == np.float64 and back.poses.shape == (50, 3)


def test_written_lines_are_planar_tum(tmp_path):
    write_tum(tmp_path / "t.tum", Trajectory([1.5], [[1.0, 2.0, math.pi / 2]]))
    header, line = (tmp_path / "t.tum").read_text().splitlines()
    assert header.startswith("#")
    f = [float(v) for v in line.split()]
    assert f[0] == 1.5 and f[1:4] == [1.0, 2.0, 0.0]
    np.testing.assert_allclose(f[4:], [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)], atol=1e-9)


def test_read_any_tum_takes_yaw_from_quaternion(tmp_path):
    # a rotation of 0.3 rad about z after a small roll, an unnormalized yaw quaternion, commas, comments
    roll, yaw = 0.05, 0.3
    qz = np.array([0, 0, math.sin(yaw / 2), math.cos(yaw / 2)])
    qx = np.array([math.sin(roll / 2), 0, 0, math.cos(roll / 2)])
    x, y, z, w = qx
    X, Y, Z, W = qz
    q = [  # the Hamilton product qz * qx
        W * x + X * w + Y * z - Z * y,
        W * y - X * z + Y * w + Z * x,
        W * z + X * y - Y * x + Z * w,
        W * w - X * x - Y * y - Z * z,
    ]
    text = (
        "# stamp x y z qx qy qz qw\n\n"
        f"1.0 1 2 0.5 {q[0]} {q[1]} {q[2]} {q[3]}\n"
        "2.0,3,4,0,0,0,2.0,0.0\n"  # 180 degrees, scale 2
    )
    (tmp_path / "t.txt").write_text(text)
    t = read_tum(tmp_path / "t.txt")
    np.testing.assert_array_equal(t.stamps, [1.0, 2.0])
    assert t.poses[0, 2] == pytest.approx(yaw, abs=1e-12)
    assert abs(t.poses[1, 2]) == pytest.approx(math.pi)
    np.testing.assert_array_equal(t.poses[:, :2], [[1, 2], [3, 4]])


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("1.0 1 2 0 0 0 0", "8 fields"),
        ("1.0 1 2 0 0 0 0 1 9", "8 fields"),
        ("1.0 1 two 0 0 0 0 1", "non-numeric value 'two'"),
        ("1.0 1 nan 0 0 0 0 1", "non-finite"),
        ("1.0 1 2 0 0 0 0 0", "zero quaternion"),
    ],
)
def test_bad_lines_name_file_and_line(tmp_path, line, match):
    path = tmp_path / "t.tum"
    path.write_text("# header\n0.0 0 0 0 0 0 0 1\n" + line + "\n")
    with pytest.raises(InputError, match=match) as info:
        read_tum(path)
    assert info.value.line == 3 and info.value.source == str(path)


def test_empty_or_missing_or_binary(tmp_path):
    (tmp_path / "e.tum").write_text("# nothing\n\n")
    with pytest.raises(InputError, match="no poses"):
        read_tum(tmp_path / "e.tum")
    with pytest.raises(InputError, match="cannot open"):
        read_tum(tmp_path / "missing.tum")
    (tmp_path / "b.tum").write_bytes(b"\xff\xd8\xff\xe0 jpeg")
    with pytest.raises(InputError, match="not a text file"):
        read_tum(tmp_path / "b.tum")


def test_write_to_missing_folder_is_output_error(tmp_path):
    with pytest.raises(OutputError):
        write_tum(tmp_path / "no" / "t.tum", Trajectory([0.0], [[0, 0, 0]]))
