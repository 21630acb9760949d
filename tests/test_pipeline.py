"""End to end: the bundled example log (a simulated 10 m hen house) through the whole pipeline."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coopslam import pipeline
from coopslam.mapping.render import map_image, render_map
from coopslam.config import preset
from coopslam.datasets.base import open_dataset
from coopslam.errors import InputError
from coopslam.io.map_server import read_map
from coopslam.io.tum import read_tum
from coopslam.se2 import relative

EXAMPLE = pipeline.example_log()
FAST = {"filter": {"particles": 8}}


@pytest.fixture(scope="module")
def improved_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("improved")
    return out, pipeline.run(EXAMPLE, out, preset("improved").updated(FAST))


def test_outputs_written_and_consistent(improved_run):
    out, result = improved_run
    for name in ("map.pgm", "map.yaml", "map.png", "trajectory.tum", "config.yaml", "report.json"):
        assert (out / name).stat().st_size > 0, name
    traj = read_tum(out / "trajectory.tum")
    report = json.loads((out / "report.json").read_text())
    assert len(traj) == report["scans_read"] == 158  # one pose per input scan
    assert 0 < report["scans_processed"] < report["scans_read"]
    assert report["seed"] == 0 and report["particles"] == 8
    m = read_map(out / "map.yaml")
    assert m.resolution == pytest.approx(0.05)
    assert np.nanmax(m.occupancy) == 1.0 and np.nanmin(m.occupancy) == 0.0


def test_trajectory_matches_ground_truth(improved_run):
    _, result = improved_run
    gt = read_tum(EXAMPLE.parent / "groundtruth.tum")
    est = result.trajectory
    assert np.allclose(gt.stamps, est.stamps, atol=1e-6)
    err = np.hypot(*(gt.poses[:, :2] - est.poses[:, :2]).T)  # both start at the origin: same frame
    assert err.max() < 0.08, err.max()
    assert np.sqrt(np.mean(err**2)) < 0.03


def test_map_matches_known_geometry(improved_run):
    """Lengths measured on the map against the simulator's truth (house length, cage-row length)."""
    from coopslam.evaluation.henhouse import evaluate_henhouse
    from coopslam.evaluation.truth import read_truth

    out, _ = improved_run
    res = evaluate_henhouse(read_truth(EXAMPLE.parent / "truth.yaml"), read_map(out / "map.yaml"))
    by_name = {q.name: q for q in res.quantities}
    for name in ("house_length", "row_length"):
        q = by_name[name]
        assert q.max_abs_error < 0.06, (name, q.max_abs_error)


def test_same_seed_same_outputs(tmp_path):
    cfg = preset("improved").updated(FAST)
    a = pipeline.run(EXAMPLE, tmp_path / "a", cfg)
    b = pipeline.run(EXAMPLE, tmp_path / "b", cfg)
    assert (tmp_path / "a" / "trajectory.tum").read_bytes() == (tmp_path / "b" / "trajectory.tum").read_bytes()
    assert (tmp_path / "a" / "map.pgm").read_bytes() == (tmp_path / "b" / "map.pgm").read_bytes()
    c = pipeline.run(EXAMPLE, None, cfg.updated({"filter": {"seed": 5}}))
    assert not np.array_equal(a.trajectory.poses, c.trajectory.poses)
    assert np.array_equal(a.trajectory.poses, b.trajectory.poses)


def test_gmapping_preset_fills_by_odometry(tmp_path):
    """gmapping preset: poses between processed scans are the last processed pose carried by odometry."""
    r = pipeline.run(EXAMPLE, None, preset("gmapping").updated(FAST))
    odom = r.odometry
    proc = {int(round(s * 1e6)) for s in r.processed.stamps}
    last = None
    for i, s in enumerate(r.trajectory.stamps):
        if int(round(s * 1e6)) in proc:
            last = i
        else:
            want = relative(odom[last], odom[i])
            got = relative(r.trajectory.poses[last], r.trajectory.poses[i])
            np.testing.assert_allclose(got, want, atol=1e-9)
    assert r.report["scans_tracked"] == 0


def test_laser_odometry_without_wheel_odometry(tmp_path):
    """The example house driven at 5 scans/s (0.1 m between scans), its odometry ignored."""
    from coopslam.sim.params import SimulationParams
    from coopslam.sim.run import simulate_henhouse

    params = SimulationParams.preset("tiny").model_dump()
    params["sensor"]["rate_hz"] = 5.0
    sim = simulate_henhouse(SimulationParams.model_validate(params), tmp_path / "sim", 0)
    log = next((tmp_path / "sim").glob("henhouse.clf*"))
    r = pipeline.run(log, None, preset("improved").updated({**FAST, "input": {"odometry": "laser"}}))
    gt = read_tum(tmp_path / "sim" / "groundtruth.tum")
    err = np.hypot(*(gt.poses[:, :2] - r.trajectory.poses[:, :2]).T)
    assert r.report["odometry"] == "laser"
    assert err.max() < 0.15, err.max()
    assert sim is not None


def test_no_odometry_is_an_error_when_wheel_is_required(tmp_path):
    from coopslam.datasets.carmen_writer import CarmenWriter

    log = tmp_path / "noodom.clf"
    with CarmenWriter(log) as w:
        for k in range(3):
            w.write("RAWLASER1 0 -1.5708 3.1416 0.0175 80 0.01 0 3 1 1 1 0 %d host %d" % (k, k))
    with pytest.raises(InputError):
        pipeline.run(log, None, preset("improved").updated({"input": {"odometry": "wheel"}}))


def test_nothing_written_when_the_input_is_bad(tmp_path):
    bad = tmp_path / "bad.clf"
    good = EXAMPLE.read_bytes()
    import gzip

    lines = gzip.decompress(good).decode().splitlines()
    lines[120] = "ROBOTLASER1 0 -3.14 6.28 x"  # malformed in the middle of the log
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    with pytest.raises(InputError) as err:
        pipeline.run(bad, out, preset("improved").updated(FAST))
    assert "bad.clf:121" in str(err.value)
    assert not (out / "map.yaml").exists() and not (out / "trajectory.tum").exists()


def test_dataset_streams(tmp_path):
    ds = open_dataset(EXAMPLE)
    first = next(iter(ds))
    assert first.n_beams > 100 and first.odom is not None


def test_fill_smoothing_keeps_processed_poses_and_the_map(tmp_path):
    base = preset("improved").updated(FAST)
    a = pipeline.run(EXAMPLE, None, base.updated({"filter": {"fill_smoothing": False}}))
    b = pipeline.run(EXAMPLE, None, base.updated({"filter": {"fill_smoothing": True}}))
    np.testing.assert_array_equal(a.processed.poses, b.processed.poses)
    np.testing.assert_array_equal(a.map.occupancy, b.map.occupancy)
    proc = np.isin(a.trajectory.stamps, a.processed.stamps)
    np.testing.assert_array_equal(a.trajectory.poses[proc], b.trajectory.poses[proc])
    assert not np.allclose(a.trajectory.poses[~proc], b.trajectory.poses[~proc])


def test_export_settings_change_the_map_not_the_trajectory():
    """The written map is drawn again from the best trajectory with its own cell size and free margin;
    the filter, and so the trajectory, does not see those settings (the back end off: a trajectory it
    moved always has its map drawn again)."""
    base = preset("improved").updated(FAST).updated({"backend": {"enabled": False}})
    own = pipeline.run(EXAMPLE, None, base.updated({"map": {"export_free_margin": base.map.free_margin}}))
    fine = pipeline.run(EXAMPLE, None, base.updated({"map": {"export_resolution": 0.025}}))
    assert not own.report["map_drawn_from_trajectory"] and fine.report["map_drawn_from_trajectory"]
    np.testing.assert_array_equal(own.trajectory.poses, fine.trajectory.poses)
    assert own.map.resolution == 0.05 and fine.map.resolution == 0.025
    known = lambda m: np.isfinite(m.occupancy).sum() * m.resolution**2  # noqa: E731
    assert known(fine.map) == pytest.approx(known(own.map), rel=0.15)  # finer cells: gaps between far rays


def test_render_map_redraws_the_filter_map():
    """With the filter's own settings, render_map at the inserted poses gives the filter's map exactly."""
    from coopslam.mapping.grid import MapSet
    from tests.synthetic import SENSOR, scan_at

    mc = preset("improved").map.model_copy(update={"export_free_margin": 0.0})
    rng = np.random.default_rng(3)
    poses = np.array([[0.1 * k, 0.02 * k, 0.05 * k] for k in range(6)])
    scans = [(SENSOR, *scan_at(p, n_beams=360, sigma=0.01, rng=rng)) for p in poses]
    maps = MapSet(1, mc.resolution, mc.tile_size)
    for p, (s, pts, hit) in zip(poses, scans):
        maps.prepare(p[None, :], s, pts)
        maps.insert(0, p, s, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max, 0.0)
    a, b = map_image(maps, 0), render_map(scans, poses, mc)
    assert a.origin == b.origin
    np.testing.assert_array_equal(a.occupancy, b.occupancy)


def test_export_l_free_draws_faces_less_towards_the_laser():
    """Two walls 4 m apart seen with 2 cm range noise from 100 poses, drawn at 2.5 cm cells. With the
    filter's log-odds (l_free -0.4 against l_occ 0.85) the cells in front of each wall, which the short
    beams hit and the long ones cross, come out occupied, and the measured width reads short; the
    export's -0.6 (the hen-house measuring setting) takes more than a third of that away (measured
    -2.6 cm and -1.0 cm)."""
    from coopslam.evaluation.measure import measure_line
    from coopslam.sim.params import MAP_FREE_LOGODDS
    from tests.synthetic import SENSOR, scan_at

    walls = np.array([(-2.0, -3.0, -2.0, 3.0), (2.0, -3.0, 2.0, 3.0)])
    rng = np.random.default_rng(11)
    n = 100
    poses = np.column_stack((rng.uniform(-0.3, 0.3, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.1, 0.1, n)))
    scans = [(SENSOR, *scan_at(p, n_beams=360, max_range=6.0, sigma=0.02, rng=rng, segments=walls)) for p in poses]
    mc = preset("improved").map.model_copy(update={"export_resolution": 0.025, "export_l_free": MAP_FREE_LOGODDS})
    assert MAP_FREE_LOGODDS == -0.6 and preset("improved").map.export_free_logodds == -0.4  # off by default

    def width_error(map_config):
        m = render_map(scans, poses, map_config)
        return np.mean([measure_line(m, (-1.0, y), (1.0, y)).length - 4.0 for y in np.linspace(-0.8, 0.8, 9)])

    biased, unbiased = width_error(mc.model_copy(update={"export_l_free": None})), width_error(mc)
    assert biased < -0.015  # both faces drawn towards the laser
    assert biased + 0.01 < unbiased < 0.005


def test_the_back_end_is_in_the_improved_preset_only_and_redraws_the_map_from_its_poses():
    assert preset("improved").backend.enabled and not preset("gmapping").backend.enabled
    base = preset("improved").updated(FAST).updated({"backend": {"enabled": False}})
    base = base.updated({"map": {"export_free_margin": base.map.free_margin}})
    off = pipeline.build_map(open_dataset(EXAMPLE, pipeline.dataset_options(base)), base, keep_scans=True)
    on = pipeline.run(EXAMPLE, None, base.updated({"backend": {"enabled": True, "submap_nodes": 4,
                                                               "loop_min_gap_nodes": 8}}))
    assert off.report["backend"] is None and len(off.scans) == off.report["scans_processed"]
    rep = on.report["backend"]
    assert rep["nodes"] == on.report["scans_processed"] and rep["submaps"] >= 2
    assert rep["relocate"]["moved"] > 0.9 * on.report["scans_read"]
    assert on.report["map_drawn_from_trajectory"]  # a trajectory the back end moved needs its own map
    redrawn = render_map(off.scans, on.processed.poses, base.map)
    np.testing.assert_array_equal(redrawn.occupancy, on.map.occupancy)
    gt = read_tum(EXAMPLE.parent / "groundtruth.tum")
    err = lambda t: np.hypot(*(gt.poses[:, :2] - t.poses[:, :2]).T)  # noqa: E731
    assert err(on.trajectory).max() < 0.08
    assert np.sqrt(np.mean(err(on.trajectory) ** 2)) < np.sqrt(np.mean(err(off.trajectory) ** 2))
