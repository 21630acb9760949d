"""MapSet: scan insertion on a tiny hand-computable grid, copy-on-write tiles shared after resampling,
tile accounting, and table growth that keeps the content where it is in the world."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.errors import ResourceError
from coopslam.kernels.grid import cell_logodds, cell_mean
from coopslam.mapping import grid
from coopslam.mapping.grid import MapSet
from coopslam.se2 import compose
from tests.synthetic import LOGODDS, SENSOR, scan_at

L_OCC, L_FREE, L_MIN, L_MAX = LOGODDS
ZERO = np.zeros(2)


def at(maps: MapSet, k: int, x: float, y: float, channel: int = 0) -> float:
    """Channel value of map k at world (x, y), read from MapSet.dense and its reported origin."""
    dense, origin = maps.dense(k, channel)
    ix = int(np.floor((x - origin[0]) / maps.resolution))
    iy = int(np.floor((y - origin[1]) / maps.resolution))
    assert 0 <= iy < dense.shape[0] and 0 <= ix < dense.shape[1]
    return float(dense[iy, ix])


def snapshot(maps: MapSet, k: int):
    return [maps.dense(k, ch) for ch in range(4)]


def assert_same(a, b):
    for (da, oa), (db, ob) in zip(a, b):
        assert oa == pytest.approx(ob, abs=1e-9)  # the origin is kept in floating point
        np.testing.assert_array_equal(da, db)


# -- insertion on a tiny grid: 0.1 m cells, 4x4-cell tiles --------------------------------------------------
POSE = np.array([0.05, 0.05, 0.0])  # sensor (at the base) in the centre of a cell
BEAMS = np.array([[0.42, 0.0], [0.44, 0.01], [0.0, 0.3], [0.62, 0.0]])  # base frame
HITS = np.array([True, True, False, True])


@pytest.fixture
def tiny():
    maps = MapSet(1, 0.1, tile_size=4)
    maps.prepare(POSE[None, :], ZERO, BEAMS)
    return maps


def test_insert_hand_computed_cells(tiny):
    n = tiny.insert(0, POSE, ZERO, BEAMS, HITS, *LOGODDS)
    # beams 0 and 1 end in the cell spanning x 0.4..0.5: log-odds once (update marker), both endpoints averaged
    assert at(tiny, 0, 0.45, 0.05) == pytest.approx(L_OCC)
    assert at(tiny, 0, 0.45, 0.05, 3) == 2.0
    assert at(tiny, 0, 0.45, 0.05, 1) == pytest.approx(0.03, abs=1e-6)  # mean of 0.47, 0.49 minus 0.45
    assert at(tiny, 0, 0.45, 0.05, 2) == pytest.approx(0.005, abs=1e-6)
    # beam 3 passes that cell: it stays occupied in this scan; the cells before its end become free
    assert at(tiny, 0, 0.55, 0.05) == pytest.approx(L_FREE)
    assert at(tiny, 0, 0.65, 0.05) == pytest.approx(L_OCC)
    for x in (0.05, 0.15, 0.25, 0.35):  # the sensor's cell is updated once although every ray starts there
        assert at(tiny, 0, x, 0.05) == pytest.approx(L_FREE)
    # beam 2 is clipped (no hit): free up to its end, the end cell itself untouched
    for y in (0.15, 0.25):
        assert at(tiny, 0, 0.05, y) == pytest.approx(L_FREE)
    assert at(tiny, 0, 0.05, 0.35) == 0.0 and at(tiny, 0, 0.05, 0.35, 3) == 0.0
    assert n == 9  # 2 hit cells + 7 free cells
    dense, _ = tiny.dense(0)
    assert np.count_nonzero(dense) == 9


def test_repeated_insertion_accumulates_and_clamps(tiny):
    tiny.insert(0, POSE, ZERO, BEAMS, HITS, *LOGODDS)
    tiny.insert(0, POSE, ZERO, BEAMS, HITS, *LOGODDS)
    assert at(tiny, 0, 0.45, 0.05) == pytest.approx(2 * L_OCC)
    assert at(tiny, 0, 0.25, 0.05) == pytest.approx(2 * L_FREE)
    assert at(tiny, 0, 0.45, 0.05, 3) == 4.0
    assert at(tiny, 0, 0.45, 0.05, 1) == pytest.approx(0.03, abs=1e-6)
    for _ in range(10):
        tiny.insert(0, POSE, ZERO, BEAMS, HITS, *LOGODDS)
    assert at(tiny, 0, 0.45, 0.05) == pytest.approx(L_MAX)
    assert at(tiny, 0, 0.25, 0.05) == pytest.approx(L_MIN)


def test_hits_only_insertion_writes_no_free_space(tiny):
    """free_space False (GMapping's particle maps): the hit cells as with free space, nothing else."""
    n = tiny.insert(0, POSE, ZERO, BEAMS, HITS, *LOGODDS, free_space=False)
    assert n == 2
    assert at(tiny, 0, 0.45, 0.05) == pytest.approx(L_OCC) and at(tiny, 0, 0.45, 0.05, 3) == 2.0
    assert at(tiny, 0, 0.65, 0.05) == pytest.approx(L_OCC)
    dense, _ = tiny.dense(0)
    assert np.count_nonzero(dense) == 2  # beam 3 passed the cell at x 0.45..0.55 and left it alone


def test_counting_hand_computed_cells(tiny):
    """GMapping's hit/visit counting: one visit per beam and cell, a hit and a visit at each hit end."""
    n = tiny.count(0, POSE, ZERO, BEAMS, HITS)
    visits = lambda x, y: at(tiny, 0, x, y, 0)  # noqa: E731
    assert visits(0.05, 0.05) == 4.0  # every ray starts in the sensor's cell: no update marker
    assert visits(0.15, 0.05) == visits(0.35, 0.05) == 3.0  # beams 0, 1, 3
    # beams 0 and 1 end in the cell at x 0.4..0.5, beam 3 passes it: 3 visits, 2 hits
    assert visits(0.45, 0.05) == 3.0 and at(tiny, 0, 0.45, 0.05, 3) == 2.0
    assert at(tiny, 0, 0.45, 0.05, 1) == pytest.approx(0.03, abs=1e-6)
    assert visits(0.55, 0.05) == 1.0 and at(tiny, 0, 0.55, 0.05, 3) == 0.0
    assert visits(0.65, 0.05) == 1.0 and at(tiny, 0, 0.65, 0.05, 3) == 1.0
    # beam 2 (no hit) visits the cells before its end, not its end
    assert visits(0.05, 0.25) == 1.0 and visits(0.05, 0.35) == 0.0
    assert n == 4 + 3 * 3 + 3 + 1 + 1 + 2  # the visits along x, then beam 2's two above the sensor's cell
    from coopslam.mapping.render import count_image

    img = count_image(tiny, 0, 0.25)
    occupied = img.trinary() == 1
    assert occupied.sum() == 2  # 2/3 and 1/1 above the quarter; 0 hits free
    assert np.isnan(img.occupancy).sum() == img.occupancy.size - 9  # 7 cells visited along x, 2 along y


def test_cell_kernels_read_the_table(tiny):
    tiny.insert(0, POSE, ZERO, BEAMS, HITS, *LOGODDS)
    ix, iy = tiny.world_to_cell([0.47, 0.05])
    assert cell_logodds(tiny.tables[0], tiny.data, tiny.shift, ix, iy) == pytest.approx(L_OCC)
    np.testing.assert_allclose(cell_mean(tiny.tables[0], tiny.data, tiny.geom, ix, iy), (0.48, 0.055), atol=1e-6)
    # unwritten and out-of-table cells: unknown, mean at the cell centre
    assert cell_logodds(tiny.tables[0], tiny.data, tiny.shift, -3, 2) == 0.0
    assert cell_logodds(tiny.tables[0], tiny.data, tiny.shift, 10_000, 2) == 0.0
    cx, cy = cell_mean(tiny.tables[0], tiny.data, tiny.geom, -3, 2)
    assert (cx, cy) == pytest.approx((tiny.geom[0] - 2.5 * 0.1, tiny.geom[1] + 2.5 * 0.1))


def test_dense_of_an_empty_map_and_bad_arguments():
    maps = MapSet(2, 0.05)
    dense, origin = maps.dense(0)
    assert dense.shape == (0, 0)
    with pytest.raises(ValueError):
        MapSet(1, 0.05, tile_size=12)
    with pytest.raises(ValueError):
        maps.resample(np.array([0, 0, 1]))


# -- copy-on-write -------------------------------------------------------------------------------------------
def _maps_with_room(n, poses):
    scans = [scan_at(p, n_beams=180, usable_range=4.0) for p in poses]
    maps = MapSet(n, 0.05, 16)
    for p, (pts, _) in zip(poses, scans):
        maps.prepare(np.tile(p, (n, 1)), SENSOR, pts)
    for k in range(n):
        for p, (pts, hit) in zip(poses, scans):
            maps.insert(k, compose(p, [0.01 * k, 0.0, 0.0]), SENSOR, pts, hit, *LOGODDS)
    return maps


def test_write_after_resample_leaves_siblings_alone():
    maps = _maps_with_room(6, [[0.0, 0.0, 0.3], [-1.8, 1.0, 1.2]])
    maps.resample(np.array([0, 0, 0, 4, 4, 5]))
    before = [snapshot(maps, k) for k in range(6)]
    assert_same(before[1], before[0])
    pts, hit = scan_at([1.5, -0.5, 2.0], n_beams=180, usable_range=4.0)
    maps.prepare(np.array([[1.5, -0.5, 2.0]]), SENSOR, pts)
    maps.insert(0, [1.5, -0.5, 2.0], SENSOR, pts, hit, *LOGODDS)
    for k in range(1, 6):
        assert_same(snapshot(maps, k), before[k])
    changed = snapshot(maps, 0)
    assert not np.array_equal(changed[0][0], before[0][0][0]) or changed[0][1] != before[0][0][1]
    # the other direction: a write to sibling 1 (sharing map 0's untouched tiles) leaves map 0 alone
    maps.insert(1, [-1.0, 1.5, 0.0], SENSOR, *scan_at([-1.0, 1.5, 0.0], n_beams=90, usable_range=2.0), *LOGODDS)
    assert_same(snapshot(maps, 0), changed)
    assert_same(snapshot(maps, 2), before[2])


def test_live_tiles_after_resample_are_shared():
    n = 20
    maps = _maps_with_room(n, [[0.0, 0.0, 0.3], [-1.8, 1.0, 1.2]])
    one_map = int(np.count_nonzero(maps.tables[0] >= 0))
    owned = sum(int(np.count_nonzero(maps.tables[k] >= 0)) for k in range(n))
    assert maps.live_tiles == owned  # before resampling every map owns its tiles
    maps.resample(np.full(n, 7))
    assert maps.live_tiles == one_map
    # every particle takes a short scan of its own: only the tiles it touches are copied
    pts, hit = scan_at([0.5, 0.5, 0.0], n_beams=90, usable_range=1.0)
    for k in range(n):
        maps.insert(k, compose([0.5, 0.5, 0.0], [0.0, 0.002 * k, 0.0]), SENSOR, pts, hit, *LOGODDS)
    touched = int(np.count_nonzero(maps.tables[0] != maps.tables[1]))
    assert 0 < touched < one_map / 3
    assert maps.live_tiles <= one_map + n * touched
    assert maps.live_tiles < 0.25 * n * one_map, (maps.live_tiles, n, one_map)
    assert maps.memory_bytes() == maps.live_tiles * maps.tile_bytes + maps.tables.nbytes


def test_saturated_free_space_is_not_copied():
    """A free-space-only scan through cells already at l_min changes nothing, so the tiles it crosses stay
    shared; one that crosses unsaturated cells copies them. Either way the map equals the unshared one."""
    pose = np.array([0.3, -0.2, 0.4])
    pts, _ = scan_at(pose, n_beams=90, usable_range=1.5)
    free_only = np.zeros(len(pts), dtype=bool)
    maps = MapSet(3, 0.05, 16)
    maps.prepare(np.tile(pose, (3, 1)), SENSOR, pts)
    for _ in range(int(np.ceil(L_MIN / L_FREE)) + 1):  # enough passes to saturate every crossed cell
        maps.insert(0, pose, SENSOR, pts, free_only, *LOGODDS)
    maps.resample(np.zeros(3, dtype=np.int64))
    shared = maps.live_tiles
    before = snapshot(maps, 0)
    maps.insert(1, pose, SENSOR, pts, free_only, *LOGODDS)
    assert maps.live_tiles == shared
    assert_same(snapshot(maps, 1), before)
    # longer beams reach unsaturated cells: those tiles are copied, map 0 keeps its content
    far = pts * 1.6
    maps.prepare(np.tile(pose, (3, 1)), SENSOR, far)
    maps.insert(2, pose, SENSOR, far, free_only, *LOGODDS)
    assert maps.live_tiles > shared
    assert_same(snapshot(maps, 0), before)
    assert np.count_nonzero(maps.dense(2)[0] < 0) > np.count_nonzero(before[0][0] < 0)


def test_unreferenced_tiles_are_freed_and_reused():
    n = 8
    rng = np.random.default_rng(3)
    maps = _maps_with_room(n, [[0.0, 0.0, 0.3]])
    for cycle in range(12):
        parents = np.sort(rng.integers(0, n, n))
        old_ids = set(np.unique(maps.tables[maps.tables >= 0]).tolist())
        kept_ids = set(np.unique(maps.tables[parents][maps.tables[parents] >= 0]).tolist())
        maps.resample(parents)
        live = maps.tables[maps.tables >= 0]
        np.testing.assert_array_equal(maps.refcount, np.bincount(live, minlength=maps.capacity))
        assert maps.live_tiles == len(kept_ids) == np.unique(live).size
        free = set(maps.free_ids[: maps.n_free[0]].tolist())
        assert free == set(range(maps.capacity)) - kept_ids  # every dropped tile is free again
        assert (old_ids - kept_ids) <= free
        cap = maps.capacity
        pose = [rng.uniform(-1, 1), rng.uniform(-1, 0.5), rng.uniform(-np.pi, np.pi)]
        pts, hit = scan_at(pose, n_beams=90, usable_range=1.5)
        maps.prepare(np.array([pose]), SENSOR, pts)
        for k in range(n):
            maps.insert(k, pose, SENSOR, pts, hit, *LOGODDS)
        if cycle > 2:  # steady state: freed tiles are reused, the pool stops growing
            assert maps.capacity == cap
    assert maps.live_tiles <= n * np.count_nonzero(maps.tables[0] >= 0)


def test_the_tile_pool_grows_to_the_scans_box_not_to_its_rays():
    # the reserve before a scan must bound the tiles it can touch; bounding each of 360 rays apart would
    # ask for thousands of tiles, the scan's bounding box holds a few dozen
    maps = MapSet(1, 0.05, tile_size=16)
    pose = np.array([0.3, -0.2, 0.4])
    pts, hit = scan_at(pose, n_beams=360, usable_range=4.0)
    maps.prepare(pose[None, :], SENSOR, pts)
    maps.insert(0, pose, SENSOR, pts, hit, *LOGODDS)
    box = np.count_nonzero(maps.tables[0] >= 0)
    assert 0 < maps.live_tiles == box
    lengths = np.hypot(*(pts - SENSOR).T)
    rays = int(np.sum(2.0 * lengths / (16 * 0.05) + 3.0))
    assert maps.capacity < 4 * box + 64 < rays  # the pool: the box's tiles, and at most one doubling


def test_growth_to_negative_coordinates_keeps_world_positions():
    pose = np.array([0.5, 0.3, 0.4])
    maps = MapSet(2, 0.05, 16, margin_tiles=1)
    pts, hit = scan_at(pose, n_beams=180, usable_range=3.0)
    maps.prepare(pose[None, :], SENSOR, pts)
    for k in range(2):
        maps.insert(k, pose, SENSOR, pts, hit, *LOGODDS)
    before = snapshot(maps, 1)
    geom0 = maps.geom.copy()
    lo_world = (-14.32, -11.73)
    far = np.array([lo_world[0] + 1.0, lo_world[1] + 1.0, 0.0])
    far_pts = np.array([[-1.0, -1.0], [1.0, 0.5]])  # the table must now reach below lo_world
    maps.prepare(far[None, :], SENSOR, far_pts)
    assert maps.geom[0] <= lo_world[0] and maps.geom[1] <= lo_world[1]
    shift = (geom0[:2] - maps.geom[:2]) / (maps.tile_size * maps.resolution)
    np.testing.assert_allclose(shift, np.round(shift), atol=1e-9)  # moved by whole tiles
    assert_same(snapshot(maps, 1), before)  # same cells at the same world positions
    # write far away into map 0: its old region keeps its values at the same world positions
    maps.insert(0, far, SENSOR, far_pts, np.array([True, False]), *LOGODDS)
    for ch in range(4):
        (old, o_old), (new, o_new) = before[ch], maps.dense(0, ch)
        r0 = round((o_old[1] - o_new[1]) / maps.resolution)
        c0 = round((o_old[0] - o_new[0]) / maps.resolution)
        assert r0 > 0 and c0 > 0
        np.testing.assert_array_equal(new[r0 : r0 + old.shape[0], c0 : c0 + old.shape[1]], old)
    assert at(maps, 0, *lo_world) == pytest.approx(L_OCC)  # the far hit, at its world position
    world_hit = compose(pose, [*pts[hit][0], 0.0])[:2]
    assert at(maps, 0, *world_hit) == at(maps, 1, *world_hit) > 0



# -- the memory a map asks for, estimated before it is allocated ----------------------------------


def test_tables_far_beyond_memory_are_refused_before_allocating():
    maps = MapSet(30, 0.05)
    maps.ensure_covers(0, 0, 100, 100)
    shape = maps.tables.shape
    with pytest.raises(ResourceError, match=r"would need [\d.]+ (TB|PB) for the tile tables of 30 maps") as err:
        maps.ensure_covers(0, 0, 20_000_000, 20_000_000)  # a pose 1000 km off
    assert "m at 0.05 m cells" in str(err.value)
    assert maps.tables.shape == shape  # nothing grew


def test_the_estimate_guards_the_tile_pool_and_the_dense_image(monkeypatch):
    pts = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0]])
    hit = np.ones(3, bool)
    maps = MapSet(1, 0.01, tile_size=4, capacity=4)
    maps.prepare(np.zeros((1, 3)), ZERO, pts)
    monkeypatch.setattr(grid, "memory_limit", lambda: maps.memory_bytes() + maps._pool_bytes() + 1000)
    with pytest.raises(ResourceError, match=r"a pool of \d+ tiles of 4 x 4 cells"):
        maps.insert(0, np.zeros(3), ZERO, pts, hit, L_OCC, L_FREE, L_MIN, L_MAX)
    monkeypatch.setattr(grid, "memory_limit", lambda: None)  # a platform that does not tell: no check
    maps.insert(0, np.zeros(3), ZERO, pts, hit, L_OCC, L_FREE, L_MIN, L_MAX)
    monkeypatch.setattr(grid, "memory_limit", lambda: maps.memory_bytes() + 1000)
    with pytest.raises(ResourceError, match=r"an image of \d+ x \d+ cells at 0.01 m"):
        maps.dense(0)


def test_memory_limit_is_the_machines():
    limit = grid.memory_limit()
    assert limit is None or limit > 2**26


def test_free_check_rejects_the_back_of_a_thick_wall(tiny):
    """matcher.free_cell: "beam" scores an endpoint only against cells whose neighbour towards the laser is
    free; "none" (GMapping's code as it runs) against any occupied cell. A wall two cells thick, hits only:
    an endpoint in its back cell matches the back cell only without the check."""
    from coopslam.kernels.scoring import score_scan

    wall = np.array([[0.45, 0.05], [0.55, 0.05]])  # the cells at x 0.4..0.5 and 0.5..0.6
    tiny.insert(0, POSE, ZERO, wall - POSE[:2], np.array([True, True]), *LOGODDS, free_space=False)
    probe = np.array([[0.48, 0.0]])  # world (0.53, 0.05): in the back cell, 2 cm short of its mean
    args = (tiny.tables[0], tiny.data, tiny.geom, POSE, ZERO, probe, 0, 0.0, 0.05, 0.075, -0.5, 1)
    s_beam, l_beam, n_beam = score_scan(*args, True)
    s_none, l_none, n_none = score_scan(*args, False)
    assert (n_beam, l_beam) == (0, pytest.approx(-0.5 / 0.075))  # the front cell is occupied: no match
    assert n_none == 1 and l_none == pytest.approx(-(0.02**2) / 0.075)
    assert s_none == pytest.approx(np.exp(-(0.02**2) / 0.05))


def test_written_map_by_counts_against_log_odds():
    """map.export_model: "counts" draws the written map by GMapping's hit/visit rule: a cell hit once in
    three visits is occupied (1/3 > 0.25), where log-odds (one hit, two passes: p 0.51) leaves it unknown;
    hits-only filter maps make the written map be drawn again."""
    from coopslam.config import MapConfig
    from coopslam.mapping.render import render_map, renders_export

    pose = np.array([0.05, 0.05, 0.0])
    hit_short = (ZERO, np.array([[0.40, 0.0]]), np.array([True]))  # ends in the cell at x 0.4..0.5
    pass_through = (ZERO, np.array([[0.90, 0.0]]), np.array([True]))  # crosses it
    scans = [hit_short, pass_through, pass_through]
    poses = np.repeat(pose[None, :], 3, axis=0)
    mc = MapConfig(resolution=0.1, export_model="counts")
    assert renders_export(mc) and renders_export(MapConfig(resolution=0.1, filter_free_space=False))
    counts = render_map(scans, poses, mc)
    logodds = render_map(scans, poses, mc.model_copy(update={"export_model": "logodds"}))

    def cell(img, x):
        ix, iy = (int(v) for v in img.world_to_cell(x, 0.05))
        return img.trinary()[iy, ix]

    assert cell(counts, 0.45) == 1 and cell(logodds, 0.45) != 1
    assert cell(counts, 0.95) == cell(logodds, 0.95) == 1  # hit twice, never passed
    # passed three times: free by counts (visited, never hit), still unknown by log-odds (p 0.23 > 0.196)
    assert cell(counts, 0.25) == 0 and cell(logodds, 0.25) == -1
