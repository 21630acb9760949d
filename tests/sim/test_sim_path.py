import numpy as np
import pytest

from coopslam.errors import ConfigError
from coopslam.se2 import wrap_angle
from coopslam.sim.henhouse import Henhouse
from coopslam.sim.params import LayoutParams, PathParams, SimulationParams
from coopslam.sim.path import smooth_route
from coopslam.sim.run import plan_route


def test_smooth_route_is_continuous_and_rounds_corners():
    route = smooth_route([(0, 0), (4, 0), (4, 3), (0, 3)], turn_radius=0.8)
    assert route.distance == pytest.approx(4 + 3 + 4 - 4 * 0.8 + 2 * (np.pi / 2) * 0.8, rel=1e-9)
    poses = route.sample(speed=0.4, rate_hz=10)
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert np.all(steps <= 0.04 + 1e-9)
    assert np.all(np.abs(wrap_angle(np.diff(poses[:, 2]))) <= 0.04 / 0.8 + 1e-9)
    np.testing.assert_allclose(poses[0], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(poses[-1, :2], [0, 3], atol=0.04)
    # Corner (4, 0) is cut by the arc: its closest pose is r(√2 − 1) away.
    d = np.min(np.hypot(poses[:, 0] - 4, poses[:, 1]))
    assert d == pytest.approx(0.8 * (np.sqrt(2) - 1), abs=0.01)


def test_reversal_turns_on_the_spot():
    route = smooth_route([(0, 0), (2, 0), (0, 0)], turn_radius=0.5)
    poses = route.sample(speed=0.5, rate_hz=10)
    assert route.distance == pytest.approx(4.0)
    # The turn of π at (2, 0) takes as long as an arc of radius 0.5: π·0.5 / (0.5 m/s) = π s.
    at_turn = np.hypot(poses[:, 0] - 2.0, poses[:, 1]) < 1e-9
    assert int(at_turn.sum()) >= int(np.pi * 10) - 1
    assert np.ptp(np.unwrap(poses[at_turn, 2])) > 0.9 * np.pi


@pytest.mark.parametrize("rows,side,aisles", [(3, 0.95, 4), (2, 0.95, 3), (3, 0.0, 2)])
def test_the_loop_drives_every_aisle_and_returns(rows, side, aisles):
    house = Henhouse(LayoutParams(house_length=20.0, row_length=16.3, rows=rows, side_aisle_width=side))
    pts = house.route(PathParams())
    ys = {round(y, 6) for y in pts[:, 1]}
    assert ys == {round(a.yc, 6) for a in house.aisles}
    assert len(house.aisles) == aisles
    assert np.hypot(*(pts[0] - pts[-1])) <= PathParams().overlap + 1e-9
    # Turns happen in the middle of the cross aisles.
    turns = {house.near_cross / 2, house.length - house.far_cross / 2, house.near_cross / 2 + PathParams().overlap}
    assert set(np.round(pts[:, 0], 6)) <= {round(x, 6) for x in turns}


@pytest.mark.parametrize("size", ["paper", "small"])
def test_presets_leave_room_for_the_robot(size):
    params = SimulationParams.preset(size)
    house = Henhouse(params.layout)
    route, gap = plan_route(house, params)
    # 0.82 m aisle, 0.50 m wide robot on the centre line: 0.16 m each side.
    assert gap == pytest.approx((0.82 - 0.50) / 2, abs=0.005)
    assert route.distance > 3 * params.layout.row_length


def test_a_robot_that_does_not_fit_is_refused():
    params = SimulationParams(
        layout=LayoutParams(house_length=20.0, row_length=16.3, rows=2), path=PathParams(robot_width=0.75)
    )
    with pytest.raises(ConfigError, match="fits|within"):
        plan_route(Henhouse(params.layout), params)


def test_cross_aisle_too_short_for_the_turn_is_refused():
    params = SimulationParams(layout=LayoutParams(house_length=8.0, row_length=6.2, rows=2))
    with pytest.raises(ConfigError, match="comes within"):
        plan_route(Henhouse(params.layout), params)
