"""``coopslam simulate henhouse``, ``coopslam measure`` and ``coopslam eval henhouse`` end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coopslam.cli.main import main
from coopslam.datasets.carmen import CarmenLog
from coopslam.evaluation.truth import read_truth
from coopslam.io.map_server import write_map
from coopslam.io.tum import read_tum
from coopslam.mapping.image import MapImage
from coopslam.sim.truthmap import map_from_scans


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "henhouse", "--out", str(out), "--size", "tiny", "--seed", "3", "--quiet"]) == 0
    scans = list(CarmenLog(out / "henhouse.clf"))
    gt = read_tum(out / "groundtruth.tum")
    write_map(out / "gtmap", map_from_scans(gt.poses, scans, 0.05))
    return out


def test_simulate_writes_the_three_files(sim, capsys):
    assert {p.name for p in sim.iterdir()} >= {"henhouse.clf", "groundtruth.tum", "truth.yaml"}
    truth = read_truth(sim / "truth.yaml")
    assert truth.seed == 3 and truth.lengths["house_length"] == 10.0


def test_simulate_options_reach_the_parameters(tmp_path, capsys):
    args = ["simulate", "henhouse", "--out", str(tmp_path), "--size", "tiny", "--quiet", "--rows", "3",
            "--aisle-width", "0.9", "--angular-resolution-deg", "2", "--scale-error", "0.01", "--mesh-pass", "0.5"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "scans" in out and "clearance" in out
    p = read_truth(tmp_path / "truth.yaml").params
    assert p["layout"]["rows"] == 3 and p["layout"]["aisle_width"] == 0.9 and p["layout"]["mesh_pass"] == 0.5
    assert p["odometry"]["scale_error"] == 0.01
    assert next(iter(CarmenLog(tmp_path / "henhouse.clf"))).n_beams == 180


def test_simulate_params_file_and_progress(tmp_path, capsys):
    (tmp_path / "p.yaml").write_text("layout: {people: 0, birds: 0}\nsensor: {dropout: 0.0}\n")
    out, params = str(tmp_path / "o"), str(tmp_path / "p.yaml")
    assert main(["simulate", "henhouse", "--out", out, "--size", "tiny", "--params", params]) == 0
    err = capsys.readouterr().err
    assert "simulating: 100%" in err
    p = read_truth(tmp_path / "o" / "truth.yaml").params
    assert p["layout"]["people"] == 0 and p["sensor"]["dropout"] == 0.0 and p["layout"]["house_length"] == 10.0


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--angular-resolution-deg", "0.7"], "divide 360"),
        (["--row-length", "12"], "no cross aisles"),
        (["--aisle-width", "0.55"], "fits"),
        # bounded, where a value ran for minutes into a 475 MB log or 2 GB of memory
        (["--angular-resolution-deg", "0.0001"], "sensor.angular_resolution_deg"),
        (["--birds", "10000000"], "layout.birds"),
        (["--house-length", "1e9"], "layout.house_length"),
    ],
)
def test_simulate_bad_parameters_are_one_line_errors(tmp_path, capsys, extra, message):
    assert main(["simulate", "henhouse", "--out", str(tmp_path), "--size", "tiny", "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coopslam simulate: error:") and message in err
    assert err.count("\n") == 1


def test_simulate_unknown_key_in_params_file(tmp_path, capsys):
    (tmp_path / "p.yaml").write_text("layout: {hens: 3}\n")
    args = ["simulate", "henhouse", "--out", str(tmp_path), "--size", "tiny", "--params", str(tmp_path / "p.yaml")]
    assert main(args) == 2
    assert "layout.hens" in capsys.readouterr().err


def test_measure(tmp_path, capsys):
    occ = np.zeros((40, 120))
    occ[:, :10] = 1.0
    occ[:, 110:] = 1.0  # free from x = -0.5 to x = 4.5
    write_map(tmp_path / "room", MapImage(occ, 0.05, (-1.0, 0.0, 0.0)))
    assert main(["measure", str(tmp_path / "room.yaml"), "--from", "1,1", "--to", "2,1", "--face", "boundary"]) == 0
    assert "length: 5.0000 m" in capsys.readouterr().out
    assert main(["measure", str(tmp_path / "room.yaml"), "--from=-0.2,1", "--to", "2,1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # Faces at the centres of the first occupied cells.
    assert d["length"] == pytest.approx(5.05) and d["edge_to"] == pytest.approx([-0.525, 1.0])
    assert main(["measure", str(tmp_path / "room.yaml"), "--from=-0.8,1", "--to", "2,1"]) == 2
    assert "obstacle" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["measure", str(tmp_path / "room.yaml"), "--from", "1;1", "--to", "2,1"])


def test_eval_henhouse_tables(sim, capsys):
    args = ["eval", "henhouse", str(sim / "truth.yaml"), str(sim / "gtmap.yaml"), str(sim / "groundtruth.tum")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "House length: true 10.000 m" in out and "Cage-row length: true 6.300 m" in out
    assert "ATE after rigid alignment: RMSE 0.000 m" in out


def test_eval_henhouse_json(sim, capsys):
    assert main(["eval", "henhouse", str(sim / "truth.yaml"), str(sim / "gtmap.yaml"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["ate"] is None
    for q in d["quantities"]:
        assert q["measured"] == q["total"] and q["max_abs_error"] <= 0.05


def test_eval_henhouse_bad_truth_file(sim, tmp_path, capsys):
    (tmp_path / "t.yaml").write_text("format: something-else\n")
    assert main(["eval", "henhouse", str(tmp_path / "t.yaml"), str(sim / "gtmap.yaml")]) == 2
    err = capsys.readouterr().err
    assert "not a coopslam-henhouse-truth file" in err and err.count("\n") == 1


@pytest.mark.parametrize("world, extra, message", [
    ("henhouse", ["--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    ("building", ["--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    ("henhouse", ["--mesh-pass", "nan"], "argument --mesh-pass: not a number: 'nan'"),
    ("henhouse", ["--rows", "2.5"], "argument --rows: not an integer: '2.5'"),
])
def test_simulate_bad_option_values(tmp_path, capsys, world, extra, message):
    with pytest.raises(SystemExit) as info:
        main(["simulate", world, "--out", str(tmp_path), "--size", "tiny", "--quiet", *extra])
    assert info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith(message)


def test_simulate_params_file_types_are_strict(tmp_path, capsys):
    (tmp_path / "p.yaml").write_text("layout:\n  rows: true\n")
    args = ["simulate", "henhouse", "--out", str(tmp_path), "--size", "tiny", "--params", str(tmp_path / "p.yaml")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "layout.rows" in err and err.count("\n") == 1
    (tmp_path / "p.yaml").write_text("layout:\n  rows: [2\n")
    assert main(args) == 2
    assert f"{tmp_path / 'p.yaml'}:3:1: invalid YAML" in capsys.readouterr().err


def test_a_failed_simulation_leaves_no_partial_log(tmp_path, monkeypatch, capsys):
    from coopslam.sim import run

    real, calls = run.scan_ranges, []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) > 5:
            raise KeyboardInterrupt  # Ctrl-C after five scans were written
        return real(*args, **kwargs)

    monkeypatch.setattr(run, "scan_ranges", failing)
    assert main(["simulate", "henhouse", "--out", str(tmp_path / "s"), "--size", "tiny", "--quiet"]) == 130
    assert capsys.readouterr().err == "coopslam simulate: interrupted\n"
    assert not (tmp_path / "s" / "henhouse.clf").exists()
