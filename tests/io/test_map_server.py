"""map_server map files: the trinary pixels, top row first, read back as map_server reads them."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from coopslam.errors import InputError, OutputError
from coopslam.io.map_server import FREE, OCCUPIED, UNKNOWN, map_pixels, read_map, write_map
from coopslam.mapping.image import MapImage


def _map() -> MapImage:
    occ = np.full((3, 4), np.nan)
    occ[0, 0] = 0.9  # bottom-left: occupied
    occ[0, 1] = 0.1  # free
    occ[2, 3] = 0.5  # between the thresholds: unknown
    return MapImage(occupancy=occ, resolution=0.05, origin=(-1.0, 2.0, 0.0))


def test_pixels_are_trinary_and_top_row_first():
    img = map_pixels(_map())
    assert img.dtype == np.uint8 and img.shape == (3, 4)
    assert img[2, 0] == OCCUPIED and img[2, 1] == FREE  # the bottom row of the map is the image's last
    assert img[0, 3] == UNKNOWN and (img == UNKNOWN).sum() == 10


def test_write_then_read(tmp_path):
    pgm, yml = write_map(tmp_path / "map", _map())
    assert pgm.read_bytes().startswith(b"P5\n# coopslam\n4 3\n255\n")
    meta = yaml.safe_load(yml.read_text())
    assert meta["image"] == "map.pgm" and meta["origin"] == [-1.0, 2.0, 0.0] and meta["resolution"] == 0.05
    back = read_map(yml)
    assert back.resolution == 0.05 and back.origin == (-1.0, 2.0, 0.0)
    np.testing.assert_array_equal(back.trinary(), _map().trinary())


def test_origin_written_without_float_noise(tmp_path):
    m = MapImage(occupancy=np.full((2, 2), np.nan), resolution=0.025, origin=(-1.6000000000000005, 0.1 + 0.2, -0.0))
    _, yml = write_map(tmp_path / "map", m)
    text = yml.read_text()
    assert yaml.safe_load(text)["origin"] == [-1.6, 0.3, 0.0]
    assert "-1.6000" not in text and "0.3000" not in text and "-0.0" not in text


def test_thresholds_decide_what_is_written():
    img = map_pixels(_map(), occupied_thresh=0.95, free_thresh=0.6)
    assert img[2, 0] == UNKNOWN and img[0, 3] == FREE


def test_read_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="map file not found"):
        read_map(tmp_path / "none.yaml")
    (tmp_path / "a.yaml").write_text("image: a.pgm\n")
    with pytest.raises(InputError, match="needs 'image', 'resolution' and 'origin'"):
        read_map(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("image: b.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(InputError, match="map image not found"):
        read_map(tmp_path / "b.yaml")


def test_write_to_a_missing_folder_is_an_output_error(tmp_path):
    with pytest.raises(OutputError, match="cannot write map"):
        write_map(tmp_path / "no" / "map", _map())
