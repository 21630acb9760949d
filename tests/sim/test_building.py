"""The office floor for loop closure: its loop, its route, its drifting odometry, its files."""

import numpy as np
import pytest
from pydantic import ValidationError

from coopslam.cli.main import build_parser, main
from coopslam.cli.simulate_building import building_params
from coopslam.config import preset
from coopslam.datasets.base import open_dataset
from coopslam.datasets.carmen import CarmenLog
from coopslam.evaluation.henhouse import evaluate_henhouse
from coopslam.evaluation.truth import read_truth
from coopslam.io.tum import read_tum
from coopslam.pipeline import build_map, dataset_options
from coopslam.se2 import wrap_angle
from coopslam.sim.building import Building
from coopslam.sim.building_params import BuildingLayoutParams, BuildingParams, LaserParams
from coopslam.sim.building_run import loop_return, odometry_gaps, simulate_building
from coopslam.sim.run import plan_route
from coopslam.sim.truthmap import map_from_scans

FILES = ("building.clf", "groundtruth.tum", "truth.yaml")


def true_drive(params: BuildingParams) -> tuple[Building, np.ndarray]:
    building = Building(params.layout)
    route, _ = plan_route(building, params)
    return building, route.sample(params.path.speed, params.sensor.rate_hz)


def visits(poses: np.ndarray, point, radius: float = 1.0) -> int:
    """How many separate times ``poses`` (n, 3) come within ``radius`` of ``point``."""
    near = np.hypot(*(poses[:, :2] - np.asarray(point)).T) < radius
    return int(np.sum(near[1:] & ~near[:-1]) + near[0])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("building")
    res = simulate_building(BuildingParams.preset("tiny"), out, 0)
    return out, res


@pytest.mark.parametrize("plan", ["ring", "eight"])
def test_the_default_loop_is_over_100_m_and_the_route_goes_round_it(plan):
    params = BuildingParams.preset("office", plan)
    building, poses = true_drive(params)
    assert 120.0 <= building.loop_length <= 160.0
    driven = float(np.sum(np.hypot(*np.diff(poses[:, :2], axis=0).T)))
    assert driven > building.loop_length + params.path.overlap - 2.0
    # The route keeps to the corridors: inside the outer walls, off the block of rooms.
    c = params.layout.corridor_width
    x, y = poses[:, 0], poses[:, 1]
    assert np.all((x > 0) & (x < building.length) & (y > 0) & (y < building.width))
    in_block = [(x > x0 + 0.1) & (x < x1 - 0.1) & (y > c + 0.1) & (y < building.width - c - 0.1) for x0, x1 in building.blocks]
    assert not np.any(np.logical_or.reduce(in_block))


@pytest.mark.parametrize("plan", ["ring", "eight"])
def test_the_route_comes_back_to_its_start_and_revisits_a_junction(plan):
    params = BuildingParams.preset("office", plan)
    building, poses = true_drive(params)
    k = loop_return(poses, building.loop_length)
    assert np.hypot(*(poses[k, :2] - poses[0, :2])) < 0.05
    assert abs(wrap_angle(poses[k, 2] - poses[0, 2])) < 1e-6
    # ... and drives on past it.
    assert np.hypot(*(poses[-1, :2] - poses[0, :2])) > 0.5 * params.path.overlap
    counts = [visits(poses, j) for j in building.junctions()]
    assert max(counts) >= 2 and min(counts) >= 1
    if plan == "eight":
        # Up the cross corridor, and both its ends passed twice.
        assert visits(poses, (building.length / 2, building.width / 2)) == 1
        assert min(counts[-2:]) >= 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_default_odometry_misses_the_start_by_3_m(seed):
    return_gap, end_gap = odometry_gaps(BuildingParams(), seed)
    assert return_gap >= 3.0 and end_gap > 1.0


def test_without_drift_the_odometry_comes_back():
    p = BuildingParams()
    still = p.model_copy(update={"odometry": p.odometry.model_copy(update={"heading_drift_deg_per_m": 0.0})})
    assert odometry_gaps(still, 0)[0] < 1.5 < 3.0 < odometry_gaps(p, 0)[0]


def test_writes_a_log_that_reads_back(tiny):
    out, res = tiny
    assert {p.name for p in out.iterdir()} == set(FILES)
    scans = list(CarmenLog(res.log))
    gt = read_tum(res.groundtruth)
    assert len(scans) == len(gt) == res.n_scans
    np.testing.assert_allclose([s.stamp for s in scans], gt.stamps)
    np.testing.assert_allclose(gt.poses[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(scans[0].odom, 0.0, atol=1e-12)
    s = scans[0]
    np.testing.assert_allclose(s.laser_offset, [0.2, 0.0, 0.0], atol=1e-5)
    assert s.n_beams == 181 and s.range_max == 30.0
    assert s.angles()[0] == pytest.approx(-0.5 * np.pi) and s.angles()[-1] == pytest.approx(0.5 * np.pi)
    # The result's gaps are the log's.
    odom = np.array([sc.odom for sc in scans])
    gaps = np.hypot(*(odom[:, :2] - gt.poses[:, :2]).T)
    assert gaps[res.return_index] == pytest.approx(res.return_gap, abs=1e-5)
    assert gaps[-1] == pytest.approx(res.end_gap, abs=1e-5)
    assert (res.return_gap, res.end_gap) == pytest.approx(odometry_gaps(BuildingParams.preset("tiny"), 0), abs=1e-12)


def test_the_first_scan_sees_the_corridor_walls(tiny):
    _, res = tiny
    truth = read_truth(res.truth)
    y = truth.start_in_house[1]  # the start faces east along the south corridor
    s = next(iter(CarmenLog(res.log)))
    a = s.angles()
    right, left = np.argmin(np.abs(a + np.pi / 2)), np.argmin(np.abs(a - np.pi / 2))
    assert s.ranges[right] == pytest.approx(y, abs=0.06)
    assert s.ranges[left] == pytest.approx(truth.lengths["corridor_width"] - y, abs=0.06)


def test_a_map_from_the_true_poses_measures_the_truth(tiny):
    _, res = tiny
    truth = read_truth(res.truth)
    scans = list(CarmenLog(res.log))
    gt = read_tum(res.groundtruth)
    ev = evaluate_henhouse(truth, map_from_scans(gt.poses, scans, 0.05), gt, gt)
    assert [q.name for q in ev.quantities] == ["corridor_width", "building_length", "building_width"]
    for q in ev.quantities:
        assert q.n_measured == len(q.lines) >= 2
        assert q.max_abs_error < 0.06
    assert ev.ate.rmse < 1e-9


def test_same_seed_same_bytes_other_seed_other_log(tmp_path, tiny):
    out, _ = tiny
    simulate_building(BuildingParams.preset("tiny"), tmp_path / "a", 0)
    simulate_building(BuildingParams.preset("tiny"), tmp_path / "b", 1)
    for name in FILES:
        assert (tmp_path / "a" / name).read_bytes() == (out / name).read_bytes()
    assert (tmp_path / "b" / "building.clf").read_bytes() != (out / "building.clf").read_bytes()


def test_truth_file_is_in_the_ground_truth_frame(tiny):
    _, res = tiny
    truth = read_truth(res.truth)
    lay = BuildingParams.preset("tiny").layout
    assert truth.seed == 0 and truth.files == {"log": "building.clf", "groundtruth": "groundtruth.tum"}
    assert truth.lengths["loop_length"] == lay.loop_length == 40.0
    assert BuildingParams.model_validate(truth.params) == BuildingParams.preset("tiny")
    # The west and east outer walls at x = -start_x and building_length - start_x.
    x0 = truth.start_in_house[0]
    line = truth.quantity("building_length").lines[0]
    assert sorted([line.edge_from[0], line.edge_to[0]]) == pytest.approx([-x0, lay.outer_length - x0], abs=1e-6)
    assert {"outer_wall", "block_wall", "door", "partition", "side_corridor"} <= set(truth.outline_segment_kinds)


def test_laser_fan():
    assert (LaserParams().n_beams, LaserParams().angle_min) == (361, pytest.approx(-0.5 * np.pi))
    hokuyo = LaserParams(fov_deg=270.0, angular_resolution_deg=1.0)
    assert (hokuyo.n_beams, hokuyo.angle_min) == (271, pytest.approx(-0.75 * np.pi))
    ring = LaserParams(fov_deg=360.0, angular_resolution_deg=1.0)
    assert (ring.n_beams, ring.angle_min) == (360, pytest.approx(-np.pi))
    with pytest.raises(ValidationError, match="does not divide"):
        LaserParams(fov_deg=270.0, angular_resolution_deg=0.8)


@pytest.mark.parametrize(
    "bad",
    [
        {"door_width": 1.8, "room_width": 2.0},
        {"corridor_width": 1.2, "pilaster_depth": 0.4},
        {"plan": "eight", "block_length": 6.0},
        {"corridor_width": 5.0},
        {"plan": "star"},
        {"doors": 3},
    ],
)
def test_layout_rejects_what_does_not_fit(bad):
    with pytest.raises(ValidationError):
        BuildingLayoutParams(**bad)


def test_the_eight_has_a_cross_corridor_the_ring_has_not():
    ring, eight = (Building(BuildingParams.preset("office", p).layout) for p in ("ring", "eight"))
    middle = (ring.length / 2, ring.width / 2 + 3.0)
    up = np.pi / 2
    # Up the middle of the floor from the south corridor: a room's door or wall in the ring, the
    # north outer wall at the far end of the cross corridor in the eight.
    start = (middle[0], ring.corridor / 2)
    assert ring.static_world().cast_rays(start, [up], 50.0).ranges[0] < ring.corridor
    hit = eight.static_world().cast_rays(start, [up], 50.0)
    assert hit.ranges[0] == pytest.approx(eight.width - eight.corridor / 2)
    assert eight.static_world().kinds[hit.kind[0]] == "outer_wall"


def test_cli_writes_the_run_and_rejects_a_bad_option(tmp_path, capsys):
    args = ["simulate", "building", "--out", str(tmp_path / "e"), "--size", "tiny", "--layout", "eight", "--quiet",
            "--fov-deg", "270", "--seed", "2"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "loop:" in out and "(eight)" in out and "off the truth back at the start" in out
    truth = read_truth(tmp_path / "e" / "truth.yaml")
    assert truth.params["layout"]["plan"] == "eight" and truth.params["sensor"]["fov_deg"] == 270.0
    assert truth.seed == 2 and next(iter(CarmenLog(tmp_path / "e" / "building.clf"))).n_beams == 271
    assert main(["simulate", "building", "--out", str(tmp_path / "x"), "--size", "tiny", "--corridor-width", "9"]) == 2
    assert "corridor_width" in capsys.readouterr().err


def test_parameters_file_under_the_layout_option_and_the_overrides(tmp_path, capsys):
    """The preset, the file's sections key by key over it, then --layout and each override given."""
    params = tmp_path / "p.yaml"
    params.write_text("layout: {plan: ring, open_doors: 0.5}\nsensor: {range_max: 20, fov_deg: 360}\n")
    args = build_parser().parse_args(["simulate", "building", "--out", str(tmp_path / "o"), "--size", "tiny",
                                      "--params", str(params), "--layout", "eight", "--fov-deg", "270"])
    p = building_params(args)
    tiny = BuildingParams.preset("tiny")
    assert (p.layout.plan, p.layout.open_doors, p.sensor.range_max, p.sensor.fov_deg) == ("eight", 0.5, 20.0, 270.0)
    assert p.layout.block_length == tiny.layout.block_length and p.sensor.rate_hz == tiny.sensor.rate_hz
    params.write_text("- not a mapping\n")
    assert main(["simulate", "building", "--out", str(tmp_path / "o"), "--params", str(params)]) == 2
    assert "expected a mapping of sections" in capsys.readouterr().err


def test_measuring_lines_keep_clear_of_doors_and_openings():
    """`coopslam eval henhouse` finds each wall over a band 0.4 m across the line: a kept line has plain
    walls over all of it, and lines are dropped where a door, alcove or opening is near."""
    building = Building(BuildingParams().layout)
    world = building.static_world()
    # Candidates every 0.5 m: many fall just beside a door's or an opening's edge.
    kept = [ln for ln in building.checked_truth_lines(spacing=0.5) if ln.quantity == "corridor_width"]
    assert len(kept) > 100
    for ln in kept:
        a, b = np.array(ln.p_from), np.array(ln.p_to)
        u = (b - a) / np.hypot(*(b - a))
        for d in np.linspace(-0.2, 0.2, 9):
            o = a + d * np.array([-u[1], u[0]])
            fwd = world.cast_rays(o, [np.arctan2(u[1], u[0])], 30.0).ranges[0]
            back = world.cast_rays(o, [np.arctan2(-u[1], -u[0])], 30.0).ranges[0]
            assert fwd + back == pytest.approx(building.corridor, abs=1e-9), ln.label


def test_the_improved_preset_learns_the_odometrys_scale(tiny):
    """The tiny floor's odometry reads 2 % long; the scale learnt from the matches takes it out."""
    out, _ = tiny
    cfg = preset("improved")
    learnt = build_map(open_dataset(out / "building.clf", dataset_options(cfg)), cfg).report["odometry_scale"]
    true_scale = 1.0 / (1.0 + BuildingParams.preset("tiny").odometry.scale_error)
    assert learnt["learnt_over_m"] > 20.0
    assert learnt["scale"] == pytest.approx(true_scale, abs=0.002)
    assert preset("gmapping").filter.odometry_scale is False  # GMapping takes its odometry as it is
