import numpy as np
import pytest

from coopslam.evaluation.measure import MeasureError, measure_line, sample_occupancy
from coopslam.io.map_server import read_map, write_map
from coopslam.mapping.image import MapImage

RES = 0.05


def room(x_left: float, x_right: float, *, width: float = 6.0, height: float = 3.0, thick: int = 3) -> MapImage:
    """A free room between two walls whose surfaces are at x_left and x_right, drawn as a scan would:
    the cell holding each surface is occupied (and `thick` cells behind it), unknown beyond."""
    w, h = int(round(width / RES)), int(round(height / RES))
    occ = np.full((h, w), np.nan)
    kl, kr = int(np.floor(x_left / RES)), int(np.floor(x_right / RES))
    occ[:, kl + 1 : kr] = 0.0
    occ[:, kl - thick + 1 : kl + 1] = 1.0
    occ[:, kr : kr + thick] = 1.0
    return MapImage(occupancy=occ, resolution=RES, origin=(0.0, 0.0, 0.0))


def test_sampling_is_bilinear_between_cell_centres():
    occ = np.array([[0.0, 1.0], [0.0, 1.0]])
    m = MapImage(occ, 1.0, (10.0, 20.0, 0.0))
    got = sample_occupancy(m, [10.5, 11.0, 11.5, 10.75], [20.5, 20.5, 21.5, 21.0])
    np.testing.assert_allclose(got, [0, 0.5, 1, 0.25])
    assert sample_occupancy(m, [50.0], [50.0], unknown=0.3)[0] == pytest.approx(0.3)


def test_inner_width_of_a_room_below_one_cell():
    m = room(0.512, 4.337)
    r = measure_line(m, (2.0, 1.5), (2.2, 1.5))
    assert abs(r.length - (4.337 - 0.512)) < RES
    # Edges at the centres of the first occupied cells: 0.525 and 4.325.
    assert r.edge_from == pytest.approx((4.325, 1.5))
    assert r.edge_to == pytest.approx((0.525, 1.5))
    # The order of the points and where they sit in the room do not matter.
    assert measure_line(m, (3.9, 1.2), (0.7, 1.2)).length == pytest.approx(r.length)


def test_centre_convention_is_unbiased_boundary_is_one_cell_short():
    rng = np.random.default_rng(0)
    errs = {"centre": [], "boundary": []}
    for _ in range(40):
        a, b = rng.uniform(0.5, 0.6), rng.uniform(4.3, 4.4)
        m = room(a, b)
        for face in errs:
            errs[face].append(measure_line(m, (2.0, 1.5), (2.5, 1.5), face=face).length - (b - a))
    c, bd = np.array(errs["centre"]), np.array(errs["boundary"])
    assert np.max(np.abs(c)) < RES
    assert abs(np.mean(c)) < 0.2 * RES
    assert np.mean(bd) == pytest.approx(-RES, abs=0.2 * RES)


def oblique_room(degrees: float) -> tuple[MapImage, float]:
    """Left wall surface on x = 0.5 (a cell boundary), right wall x = 6 + slope (y - 2); a cell is
    occupied when the surface crosses it or lies left of it (beam endpoints would land in it)."""
    w, h = 160, 80
    ys, xs = (np.mgrid[0:h, 0:w] + 0.5) * RES
    slope = np.tan(np.deg2rad(degrees))
    occ = np.where(xs + RES / 2 <= 6.0 + slope * (ys - 2.0), 0.0, 1.0)
    occ[:, :10] = 1.0
    occ[:, :7] = np.nan
    return MapImage(occ, RES, (0.0, 0.0, 0.0)), slope


def test_sub_cell_from_a_face_at_an_angle_across_a_wide_band():
    m, slope = oblique_room(10.0)
    wide, narrow = [], []
    for y in np.linspace(1.0, 3.0, 41):
        true = 6.0 + slope * (y - 2.0) - 0.5
        # The left surface is on a cell boundary: the "boundary" convention is exact there, and the right
        # face, a whole cell past its crossing on average, is found by the band's average.
        wide.append(measure_line(m, (3.0, y), (3.5, y), band=15, face="boundary").length - true + RES / 2)
        narrow.append(measure_line(m, (3.0, y), (3.5, y), band=1, face="boundary").length - true + RES / 2)
    wide, narrow = np.abs(wide), np.abs(narrow)
    assert np.max(narrow) > 0.3 * RES  # one line: quantized to the cell
    assert np.max(wide) < 0.1 * RES  # the line through the band's edges: well below a cell
    assert np.mean(wide) < 0.25 * np.mean(narrow)


def test_length_of_an_object_from_points_either_side():
    occ = np.zeros((40, 200))
    occ[15:25, 40:160] = 1.0  # cells 40..159: x from 2.0 to 8.0
    m = MapImage(occ, RES, (0.0, 0.0, 0.0))
    r = measure_line(m, (1.0, 1.0), (9.0, 1.0), face="boundary")
    assert r.length == pytest.approx(6.0, abs=1e-9)
    assert measure_line(m, (1.0, 1.0), (9.0, 1.0)).length == pytest.approx(6.0 - RES, abs=1e-9)


def test_a_hole_in_a_face_or_a_stray_cell_is_outvoted_by_the_band():
    m = room(0.512, 4.337)
    occ = m.occupancy.copy()
    row = int(1.5 / RES)
    occ[row, int(4.337 / RES)] = 0.0  # hole in the right wall on the line
    occ[row, int(3.0 / RES)] = 1.0  # a stray hit on the line
    holed = MapImage(occ, RES, m.origin)
    for y in (1.5, 1.525):  # on a cell boundary (3 of the 5 lines see the hole), on the hole row
        clean = measure_line(m, (2.0, y), (2.2, y))
        assert measure_line(holed, (2.0, y), (2.2, y)).length == pytest.approx(clean.length, abs=0.35 * RES)
    # A single line through the hole and the stray cell is fooled.
    assert measure_line(holed, (2.0, 1.525), (2.2, 1.525), band=1).length < clean.length - 1.0


def test_unknown_cells_in_front_of_a_wall_are_not_an_edge():
    m = room(0.512, 4.337)
    occ = m.occupancy.copy()
    occ[:, int(4.0 / RES) : int(4.337 / RES)] = np.nan
    r = measure_line(MapImage(occ, RES, m.origin), (2.0, 1.5), (2.2, 1.5))
    assert r.edge_from[0] == pytest.approx(4.325)


def test_errors():
    m = room(0.512, 4.337)
    with pytest.raises(MeasureError, match="obstacle"):
        measure_line(m, (0.52, 1.5), (2.0, 1.5))
    with pytest.raises(MeasureError, match="no edge"):
        measure_line(m, (2.0, 1.5), (2.0, 1.6))  # along the walls: nothing up or down
    with pytest.raises(MeasureError, match="differ"):
        measure_line(m, (2.0, 1.5), (2.0, 1.5))


def test_same_result_from_the_map_files(tmp_path):
    m = room(0.512, 4.337)
    write_map(tmp_path / "room", m)
    back = read_map(tmp_path / "room.yaml")
    expected = measure_line(m, (2.0, 1.5), (2.2, 1.5)).length
    assert measure_line(back, (2.0, 1.5), (2.2, 1.5)).length == pytest.approx(expected)


def test_unknown_cells_can_end_the_free_space():
    """A mesh face the map left unknown (beams passed it): seen through by default, a face with unknown=1."""
    m = room(0.512, 4.337)
    occ = m.occupancy.copy()
    k = int(np.floor(4.337 / RES))
    occ[:, k - 6 : k] = np.nan  # the last 0.3 m before the right wall unknown
    unknown_face = MapImage(occ, RES, m.origin)
    through = measure_line(unknown_face, (2.0, 1.5), (2.2, 1.5))
    stop = measure_line(unknown_face, (2.0, 1.5), (2.2, 1.5), unknown=1.0)
    assert through.edge_from[0] == pytest.approx(4.325)
    assert stop.edge_from[0] == pytest.approx((k - 6) * RES + RES / 2)
    # The left face is occupied: the same either way.
    assert stop.edge_to == pytest.approx(through.edge_to)
