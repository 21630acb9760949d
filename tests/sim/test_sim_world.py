import numpy as np
import pytest

from coopslam.sim.henhouse import Henhouse
from coopslam.sim.params import LayoutParams
from coopslam.sim.world import Mover, WorldBuilder


def small_house(**kw) -> Henhouse:
    base = dict(house_length=20.0, row_length=16.3, rows=2)
    return Henhouse(LayoutParams(**{**base, **kw}))


def test_beam_down_an_aisle_hits_the_end_wall_at_the_true_distance():
    house = small_house()
    world = house.world(np.random.default_rng(0))
    for aisle in house.aisles:
        x = 3.0
        # Mesh draws on: a beam along the aisle crosses no face, so it always reaches the wall.
        for rng in (None, np.random.default_rng(1)):
            fwd = world.cast_rays((x, aisle.yc), [0.0], 40.0, rng=rng)
            back = world.cast_rays((x, aisle.yc), [np.pi], 40.0, rng=rng)
            assert fwd.ranges[0] == pytest.approx(house.length - x, abs=1e-9)
            assert back.ranges[0] == pytest.approx(x, abs=1e-9)
            assert world.kinds[fwd.kind[0]] == "end_wall"


def test_beam_across_an_aisle_hits_the_cage_faces():
    house = small_house(feed_trough_depth=0.0)
    world = house.static_world()
    inner = [a for a in house.aisles if a.inner][0]
    x = 5.5  # between posts and dividers
    up = world.cast_rays((x, inner.yc), [np.pi / 2], 40.0)
    down = world.cast_rays((x, inner.yc), [-np.pi / 2], 40.0)
    assert up.ranges[0] + down.ranges[0] == pytest.approx(house.layout.aisle_width, abs=1e-9)
    assert world.kinds[up.kind[0]] == world.kinds[down.kind[0]] == "cage_face"


def test_out_of_range_is_inf_and_kind_minus_one():
    house = small_house()
    world = house.static_world()
    hits = world.cast_rays((3.0, house.aisles[0].yc), [0.0], 5.0)
    assert np.isinf(hits.ranges[0]) and hits.kind[0] == -1


@pytest.mark.parametrize("origin", [(3.0, 0.475), (0.9, 2.0), (18.2, 1.0), (10.0, 2.185)])
def test_binned_caster_matches_the_reference(origin):
    house = small_house()
    world = house.world(np.random.default_rng(3))
    inc = 2 * np.pi / 720
    a0 = -np.pi + 0.3
    fast = world.cast_scan(origin, a0, inc, 720, 40.0, time=12.5)
    ref = world.cast_rays(origin, a0 + inc * np.arange(720), 40.0, time=12.5)
    both = np.isfinite(ref.ranges)
    assert np.array_equal(np.isfinite(fast.ranges), both)
    np.testing.assert_allclose(fast.ranges[both], ref.ranges[both], atol=1e-9)
    np.testing.assert_array_equal(fast.kind, ref.kind)


def test_partial_fan_matches_the_reference():
    box = [(-2, -2), (3, -2), (3, 4), (-2, 4)]
    world = WorldBuilder().polyline(box, "wall", closed=True).circle((1, 1), 0.3, "p").build()
    inc = np.deg2rad(0.5)
    fast = world.cast_scan((0.2, 0.1), 2.5, inc, 300, 40.0)  # 150°, wrapping past +π
    ref = world.cast_rays((0.2, 0.1), 2.5 + inc * np.arange(300), 40.0)
    np.testing.assert_allclose(fast.ranges, ref.ranges, atol=1e-9)


def test_circle_range():
    world = WorldBuilder().circle((5.0, 0.0), 0.5, "pillar").build()
    hits = world.cast_rays((0.0, 0.0), [0.0, np.arctan2(0.5, 5.0) * 0.5, np.pi], 40.0)
    assert hits.ranges[0] == pytest.approx(4.5)
    assert 4.5 < hits.ranges[1] < 5.0
    assert np.isinf(hits.ranges[2])


def test_mesh_passes_about_the_set_fraction():
    p = 0.3
    world = (
        WorldBuilder()
        .segment((1.0, -20.0), (1.0, 20.0), "mesh", p)
        .segment((2.0, -20.0), (2.0, 20.0), "wall")
        .build()
    )
    rng = np.random.default_rng(7)
    inc = np.deg2rad(0.25)
    angles = -np.pi + inc * np.arange(1440)
    near_normal = np.abs(angles) < np.deg2rad(8)  # cos > 0.99
    passed = total = 0
    for _ in range(100):
        hits = world.cast_scan((0.0, 0.0), -np.pi, inc, 1440, 40.0, rng=rng)
        k = hits.kind[near_normal]
        passed += int(np.sum(k == world.kind_index("wall")))
        total += k.shape[0]
    frac = passed / total
    sigma = np.sqrt(p * (1 - p) / total)
    assert abs(frac - p * 0.995) < 5 * sigma + 0.005
    # At grazing incidence the mesh closes up: pass probability p·cos φ.
    hits = world.cast_scan((0.0, 0.0), -np.pi, inc, 1440, 40.0, rng=rng)
    grazing = (np.abs(angles) > np.deg2rad(80)) & (np.abs(angles) < np.deg2rad(90)) & np.isfinite(hits.ranges)
    assert np.mean(hits.kind[grazing] == world.kind_index("wall")) < 0.15


def test_same_rng_same_draws():
    world = small_house().world(np.random.default_rng(0))
    a = world.cast_scan((3.0, 2.185), -np.pi, np.deg2rad(0.5), 720, 40.0, time=1.0, rng=np.random.default_rng(5))
    b = world.cast_scan((3.0, 2.185), -np.pi, np.deg2rad(0.5), 720, 40.0, time=1.0, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a.ranges, b.ranges)


def test_mover_goes_back_and_forth():
    m = Mover(np.array([[0.0, 0.0], [2.0, 0.0]]), speed=1.0, radius=0.2, kind="person")
    np.testing.assert_allclose(m.position(0.5), [0.5, 0.0])
    np.testing.assert_allclose(m.position(3.0), [1.0, 0.0])
    np.testing.assert_allclose(m.position(4.5), [0.5, 0.0])


def test_movers_only_with_a_time():
    house = small_house(people=1, birds=0)
    world = house.world(np.random.default_rng(0))
    person = world.movers[0]
    t = 3.0
    c = person.position(t)
    o = c + np.array([-1.0, 0.0])
    with_time = world.cast_rays(o, [0.0], 40.0, time=t)
    without = world.cast_rays(o, [0.0], 40.0)
    assert with_time.ranges[0] == pytest.approx(1.0 - person.radius, abs=1e-9)
    assert without.ranges[0] > with_time.ranges[0]


def test_caged_hens_stand_inside_the_cages():
    house = small_house(caged_hens=0.5, people=0, birds=0)
    world = house.world(np.random.default_rng(2))
    hens = world.circles[world.circle_kind == world.kind_index("hen")]
    cages = sum(2 * (len(house.divider_xs(row)) + 1) for row in house.rows)
    assert 0.3 * cages < len(hens) < 0.7 * cages
    for x, y, r in hens:
        row = next(rw for rw in house.rows if rw.y0 <= y <= rw.y1)
        assert row.x0 + r < x < row.x1 - r
        assert min(y - row.y0, abs(y - row.yc), row.y1 - y) > r
    assert "hen" not in house.static_world().kinds
    none = small_house(caged_hens=0.0).world(np.random.default_rng(2))
    assert "hen" not in none.kinds
