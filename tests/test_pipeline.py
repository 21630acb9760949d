"""End to end: the bundled example log (a simulated 10 m hen house) through the whole pipeline."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coopslam import pipeline
from coopslam.config import preset
from coopslam.datasets.base import open_dataset
from coopslam.errors import InputError
from coopslam.evaluation.trajectory import read_tum
from coopslam.mapping.io import read_map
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
    from coopslam.sim.truth import read_truth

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
