"""``coopslam measure``: negative points after their option, and every bad value (points, map files,
options) refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coopslam.cli.arguments import join_negative_values
from coopslam.cli.main import main
from coopslam.io.map_server import write_map
from coopslam.mapping.image import MapImage


@pytest.fixture
def room(tmp_path):
    """A room free from x = -0.5 to 4.5 m (walls of 0.5 m either side), 2 m deep."""
    occ = np.zeros((40, 120))
    occ[:, :10] = 1.0
    occ[:, 110:] = 1.0
    write_map(tmp_path / "room", MapImage(occ, 0.05, (-1.0, 0.0, 0.0)))
    return tmp_path / "room.yaml"


def test_a_negative_point_after_its_option(room, capsys):
    assert main(["measure", str(room), "--from", "-0.2,1", "--to", "2,1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["from"] == [-0.2, 1.0] and d["length"] == pytest.approx(5.05)
    assert main(["measure", str(room), "--to", "-.25,1.5", "--from", "3,1.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["to"] == [-0.25, 1.5]


def test_join_negative_values_leaves_everything_else():
    assert join_negative_values(["--from", "-1,2", "--export-l-free", "-0.6", "-q", "--", "--x", "-1,2"]) == [
        "--from=-1,2", "--export-l-free", "-0.6", "-q", "--", "--x", "-1,2"]
    assert join_negative_values(["--from=-1,2", "--to", "3,4"]) == ["--from=-1,2", "--to", "3,4"]


@pytest.mark.parametrize("args, message", [
    (["--from", "nan,1", "--to", "2,1"], "not a number: 'nan'"),
    (["--from", "1,1", "--to", "inf,1"], "not a finite number"),
    (["--from", "1,1", "--to", "2,1", "--band", "-1"], "argument --band: must be >= 1"),
    (["--from", "1,1", "--to", "2,1", "--band", "nan"], "argument --band: not a number"),
    (["--from", "1,1", "--to", "2,1", "--threshold", "2"], "argument --threshold: must be <= 1"),
    (["--from", "1,1", "--to", "2,1", "--threshold", "0"], "argument --threshold: must be > 0"),
    (["--from", "1,1", "--to", "2,1", "--threshold", "NaN"], "argument --threshold: not a number"),
])
def test_bad_options_are_refused(room, capsys, args, message):
    with pytest.raises(SystemExit) as info:
        main(["measure", str(room), *args])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1].endswith(message) or message in err, err


@pytest.mark.parametrize("args, message", [
    (["--from", "1e300,1", "--to", "2,1"], "off the map"),
    (["--from", "1,1", "--to", "2,-1e300"], "off the map"),
    (["--from", "1,1", "--to", "2,1", "--band", "1e9"], "band must be 1 to 200 cells"),
])
def test_points_far_off_the_map_and_huge_bands_are_one_line(room, capsys, args, message):
    assert main(["measure", str(room), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith("coopslam measure: error:"), err


@pytest.mark.parametrize("yaml_bytes, message", [
    (b"image: room.pgm\nresolution: 0\norigin: [0, 0, 0]\n", "resolution must be a positive number"),
    (b"image: room.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n", "resolution must be a positive number"),
    (b"image: room.pgm\nresolution: .nan\norigin: [0, 0, 0]\n", "resolution must be a positive number"),
    (b"image: room.pgm\nresolution: .inf\norigin: [0, 0, 0]\n", "resolution must be a positive number"),
    (b"image: room.pgm\nresolution: fine\norigin: [0, 0, 0]\n", "must be a number"),
    (b"image: room.pgm\nresolution: 0.05\norigin: [.nan, 0, 0]\n", "origin must be finite"),
    (b"image: room.pgm\nresolution: 0.05\norigin: 3\n", "origin"),
    (b"image: room.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: maybe\n", "'negate' must be 0 or 1"),
    (b"image: room.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
    (b"image: room.pgm\nresolution: \xff\xfe\norigin: [0, 0, 0]\n", "not a text file"),
    (b"image: room.pgm\nresolution: [0.05\norigin: [0, 0, 0]\n", "invalid YAML"),
])
def test_bad_map_files_are_one_line(room, capsys, yaml_bytes, message):
    bad = room.with_name("bad.yaml")
    bad.write_bytes(yaml_bytes)
    assert main(["measure", str(bad), "--from", "1,1", "--to", "2,1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "bad.yaml" in err, err
