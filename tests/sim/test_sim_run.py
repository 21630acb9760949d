import numpy as np
import pytest

from coopslam.datasets.carmen import CarmenLog
from coopslam.evaluation.truth import read_truth, write_truth
from coopslam.io.tum import read_tum
from coopslam.progress import Progress
from coopslam.sim.params import SimulationParams
from coopslam.sim.run import path_offset, simulate_henhouse


class Counted(Progress):
    """Records the total it was given and the units counted."""

    def __init__(self) -> None:
        self.total, self.done = None, 0

    def reset(self, total=None) -> None:
        self.total, self.done = total, 0

    def update(self, n=1) -> None:
        self.done += n


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    counted = Counted()
    res = simulate_henhouse(SimulationParams.preset("tiny"), out, 0, progress=counted)
    return out, res, counted


def test_writes_log_groundtruth_and_truth(tiny):
    out, res, counted = tiny
    assert {p.name for p in out.iterdir()} == {"henhouse.clf", "groundtruth.tum", "truth.yaml"}
    scans = list(CarmenLog(res.log))
    gt = read_tum(res.groundtruth)
    assert len(scans) == len(gt) == res.n_scans
    np.testing.assert_allclose([s.stamp for s in scans], gt.stamps)
    np.testing.assert_allclose(gt.poses[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(scans[0].odom, 0.0, atol=1e-12)
    np.testing.assert_allclose(scans[0].laser_offset, [0.15, 0.0, 0.0], atol=1e-5)
    assert scans[0].n_beams == 360 and scans[0].range_max == 40.0
    assert (counted.total, counted.done) == (res.n_scans, res.n_scans)


def test_scans_see_the_house_from_the_true_poses(tiny):
    _, res, _ = tiny
    truth = read_truth(res.truth)
    gt = read_tum(res.groundtruth)
    scans = list(CarmenLog(res.log))
    # At the start the robot faces along the first aisle: the end wall behind it is at x = -near/2.
    s = scans[0]
    back = s.ranges[0]  # beam 0 points backwards
    assert back - s.laser_offset[0] == pytest.approx(truth.lengths["near_cross_aisle"] / 2, abs=0.08)
    # Most beams return; about 1% drop out (range 0).
    r = np.concatenate([sc.ranges for sc in scans])
    assert 0.003 < np.mean(r == 0.0) < 0.03


def test_odometry_drifts_from_the_truth(tiny):
    _, res, _ = tiny
    gt = read_tum(res.groundtruth)
    odom = np.array([s.odom for s in CarmenLog(res.log)])
    err = np.hypot(*(odom[:, :2] - gt.poses[:, :2]).T)
    assert err[0] == 0.0 and 0.01 < err[-1] < 2.0


def test_same_seed_same_bytes_other_seed_other_log(tmp_path, tiny):
    out, _, _ = tiny
    simulate_henhouse(SimulationParams.preset("tiny"), tmp_path / "a", 0)
    simulate_henhouse(SimulationParams.preset("tiny"), tmp_path / "b", 1)
    for name in ("henhouse.clf", "groundtruth.tum", "truth.yaml"):
        assert (tmp_path / "a" / name).read_bytes() == (out / name).read_bytes()
    assert (tmp_path / "b" / "henhouse.clf").read_bytes() != (out / "henhouse.clf").read_bytes()
    assert (tmp_path / "b" / "groundtruth.tum").read_bytes() == (out / "groundtruth.tum").read_bytes()


def test_truth_file_round_trip(tmp_path, tiny):
    _, res, _ = tiny
    truth = read_truth(res.truth)
    assert [q.name for q in truth.quantities] == ["house_length", "aisle_width", "row_length"]
    assert truth.quantity("house_length").true_length == 10.0
    assert all(len(q.lines) >= 4 for q in truth.quantities)
    assert truth.seed == 0 and truth.files == {"log": "henhouse.clf", "groundtruth": "groundtruth.tum"}
    assert SimulationParams.model_validate(truth.params) == SimulationParams.preset("tiny")
    write_truth(tmp_path / "t.yaml", truth)
    assert (tmp_path / "t.yaml").read_bytes() == res.truth.read_bytes()


def test_truth_lines_are_in_the_ground_truth_frame(tiny):
    _, res, _ = tiny
    truth = read_truth(res.truth)
    near = truth.lengths["near_cross_aisle"]
    start_x = truth.start_in_house[0]
    assert start_x == pytest.approx(near / 2)  # the tiny preset does not jitter the path
    # The end walls in the outline sit at x = -start_x and x = house_length - start_x.
    walls = truth.outline_segments[[k == "end_wall" for k in truth.outline_segment_kinds]]
    np.testing.assert_allclose(sorted(walls[:, 0]), [-start_x, 10.0 - start_x], atol=1e-6)
    first = truth.quantity("house_length").lines[0]
    assert -start_x < first.p_from[0] < first.p_to[0] < 10.0 - start_x


def test_truth_lines_carry_their_true_edges(tiny):
    _, res, _ = tiny
    truth = read_truth(res.truth)
    for q in truth.quantities:
        for ln in q.lines:
            d = np.hypot(*(np.subtract(ln.edge_from, ln.edge_to)))
            assert d == pytest.approx(q.true_length, abs=2e-6)
            # Both edges lie on the line.
            u = np.subtract(ln.p_to, ln.p_from)
            for e in (ln.edge_from, ln.edge_to):
                w = np.subtract(e, ln.p_from)
                assert abs(u[0] * w[1] - u[1] * w[0]) < 1e-5
    # Aisle widths end at the cage faces: either side of the aisle centre line.
    ln = truth.quantity("aisle_width").lines[0]
    assert ln.edge_from[1] > ln.p_to[1] > ln.p_from[1] > ln.edge_to[1]


def _jittered(jitter: float = 0.05) -> SimulationParams:
    p = SimulationParams.preset("tiny")
    return p.model_copy(update={"path": p.path.model_copy(update={"start_jitter": jitter})})


def test_path_offset_is_seeded_and_bounded():
    params = _jittered()
    a = [path_offset(params, np.random.default_rng(s)) for s in range(50)]
    assert all(0.0 <= v < params.path.start_jitter for o in a for v in o)
    assert np.ptp([o[0] for o in a]) > 0.5 * params.path.start_jitter  # the phase varies with the seed
    np.testing.assert_array_equal(a[3], path_offset(params, np.random.default_rng(3)))
    np.testing.assert_array_equal(path_offset(_jittered(0.0), np.random.default_rng(0)), [0.0, 0.0])


def test_start_jitter_shifts_the_path_not_the_house(tmp_path):
    """With the jitter off the start sits at the cross aisle's centre; the jittered run starts within
    the jitter of it, and the house (its true lengths) is the same."""
    params = _jittered()
    a = read_truth(simulate_henhouse(_jittered(0.0), tmp_path / "a", 0).truth)
    b = read_truth(simulate_henhouse(params, tmp_path / "b", 0).truth)
    assert a.start_in_house[0] == pytest.approx(a.lengths["near_cross_aisle"] / 2)
    d = np.subtract(b.start_in_house[:2], a.start_in_house[:2])
    assert np.all((d >= 0) & (d < params.path.start_jitter)) and np.hypot(*d) > 0
    assert a.lengths == b.lengths


def test_lines_of_a_face_the_route_only_glimpses_are_left_out():
    """The tiny house's route (two rows, three aisles) comes back along the far cross aisle: row 1's near
    end is only glimpsed from the aisles beside it, by the coarse sensor. The small house's denser
    sensor sees it; the paper house's route (four aisles) drives past every near end."""
    from coopslam.sim.henhouse import Henhouse
    from coopslam.sim.run import measurable_lines, plan_route

    def dropped(size):
        params = SimulationParams.preset(size)
        rng_place = np.random.default_rng(0).spawn(4)[3]  # as simulate_henhouse(..., 0) places its path
        house = Henhouse(params.layout)
        route, _ = plan_route(house, params, path_offset(params, rng_place))
        lines = house.checked_truth_lines()
        kept = measurable_lines(house, lines, route, params)
        return sorted({ln.label for ln in lines} - {ln.label for ln in kept})

    assert dropped("tiny") == ["row 1 y0.30", "row 1 y1.00", "row 1 y1.15"]
    assert dropped("small") == [] and dropped("paper") == []
