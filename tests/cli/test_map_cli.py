"""``coopslam map``: smoke test and bad-input handling at the command line."""

from __future__ import annotations

import gzip
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from coopslam import pipeline
from coopslam.cli.main import main


def test_map_smoke(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["map", str(pipeline.example_log()), "--out", str(out), "--particles", "5", "--preset", "gmapping"])
    assert rc == 0
    assert "158 scans" in capsys.readouterr().out
    cfg = (out / "config.yaml").read_text()
    assert "hillclimb" in cfg and "systematic" in cfg and "particles: 5" in cfg
    # the written configuration runs again and gives the same trajectory
    rc = main(["map", str(pipeline.example_log()), "--out", str(tmp_path / "again"), "--config", str(out / "config.yaml"), "-q"])
    assert rc == 0
    assert (out / "trajectory.tum").read_bytes() == (tmp_path / "again" / "trajectory.tum").read_bytes()


def test_export_resolution_sets_the_written_map(tmp_path):
    out = tmp_path / "fine"
    rc = main(["map", str(pipeline.example_log()), "--out", str(out), "--particles", "4", "-q",
               "--export-resolution", "0.025"])
    assert rc == 0
    from coopslam.io.map_server import read_map

    assert read_map(out / "map.yaml").resolution == pytest.approx(0.025)
    report = json.loads((out / "report.json").read_text())
    assert report["map_drawn_from_trajectory"] and report["map_resolution"] == pytest.approx(0.025)
    assert "export_resolution: 0.025" in (out / "config.yaml").read_text()
    assert main(["map", str(pipeline.example_log()), "--out", str(tmp_path / "o"), "--export-resolution", "0"]) == 2


def test_loops_turn_the_back_end_on_and_off(tmp_path):
    out = tmp_path / "with-loops"
    assert main(["map", str(pipeline.example_log()), "--out", str(out), "--particles", "4", "-q", "--preset",
                 "gmapping", "--loops"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["backend"]["nodes"] == report["scans_processed"]
    assert "enabled: true" in (out / "config.yaml").read_text()
    # --no-loops turns it off again over a configuration that has it on
    off = tmp_path / "filter-only"
    assert main(["map", str(pipeline.example_log()), "--out", str(off), "--particles", "4", "-q",
                 "--config", str(out / "config.yaml"), "--no-loops"]) == 0
    assert json.loads((off / "report.json").read_text())["backend"] is None


def test_map_default_input_and_bag_out(tmp_path):
    out = tmp_path / "o"
    rc = main(["map", "--out", str(out), "--particles", "4", "-q", "--bag-out", str(tmp_path / "run.mcap"),
               "--bag-scans"])
    assert rc == 0
    assert json.loads((out / "report.json").read_text())["scans_read"] == 158
    from rosbags.highlevel import AnyReader

    from coopslam.io.map_server import FREE, OCCUPIED, map_pixels, read_map

    got = {}
    with AnyReader([tmp_path / "run.mcap"]) as reader:
        for c, _, raw in reader.messages():
            got.setdefault(c.topic, []).append(reader.deserialize(raw, c.msgtype))
    assert set(got) == {"/map", "/trajectory", "/tf", "/tf_static", "/scan"}
    assert len(got["/scan"]) == 158
    # the grid is the PGM's trinary map: what Nav2's static layer reads as lethal, free and unknown
    pgm = map_pixels(read_map(out / "map.yaml"))[::-1].reshape(-1)
    np.testing.assert_array_equal(got["/map"][0].data, np.where(pgm == OCCUPIED, 100, np.where(pgm == FREE, 0, -1)))
    pairs = {(t.header.frame_id, t.child_frame_id) for msg in got["/tf"] for t in msg.transforms}
    assert pairs == {("map", "odom"), ("odom", "base_link")}  # a CARMEN log: the default frames
    assert main(["map", "--out", str(tmp_path / "x"), "-q", "--bag-scans"]) == 2  # needs --bag-out


@pytest.mark.parametrize("content, where", [
    ("FLASER 3 1.0 2.0\n", ":1"),
    ("ODOM 0 0 0 0 0 0 1.0 h 1.0\nFLASER 2 1.0 abc 0 0 0 0 0 0 2.0 h 2.0\n", ":2"),
    ("# only comments\n", "no laser scans"),
])
def test_bad_logs_one_line_error(tmp_path, capsys, content, where):
    log = tmp_path / "bad.clf"
    log.write_text(content)
    out = tmp_path / "out"
    rc = main(["map", str(log), "--out", str(out), "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "bad.clf" in err and where in err, err
    assert not (out / "map.yaml").exists()


def test_unwritable_output(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["map", str(pipeline.example_log()), "--out", str(blocker / "sub"), "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "cannot write" in err


def test_missing_input_and_bad_option_values(tmp_path, capsys):
    assert main(["map", str(tmp_path / "nope.clf"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["map", str(pipeline.example_log()), "--out", str(tmp_path / "o"), "--particles", "0"]) == 2
    assert "particles" in capsys.readouterr().err


def test_no_traceback_from_the_command(tmp_path):
    log = tmp_path / "t.clf.gz"
    log.write_bytes(pipeline.example_log().read_bytes()[:5000])  # truncated gzip
    p = subprocess.run([sys.executable, "-m", "coopslam", "map", str(log), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "t.clf.gz" in p.stderr and len(p.stderr.strip().splitlines()) == 1


# -- bad values refused in one line; a failed run leaves an earlier one's files --------------------


def corrupted_log(path, scan: int, dx: float) -> int:
    """The example log with scan ``scan``'s odometry (and laser pose) moved ``dx`` m; returns its line."""
    lines, k, where = [], 0, None
    with gzip.open(pipeline.example_log(), "rt") as f:
        for lineno, line in enumerate(f, start=1):
            t = line.split()
            if t and t[0] == "ROBOTLASER1":
                if k == scan:
                    n = int(t[8])
                    i = 10 + n + int(t[9 + n])  # laser x, then robot x three fields on
                    t[i], t[i + 3] = f"{float(t[i]) + dx:.6f}", f"{float(t[i + 3]) + dx:.6f}"
                    line, where = " ".join(t) + "\n", lineno
                k += 1
            lines.append(line)
    path.write_text("".join(lines))
    return where


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coopslam map: error: "), err
    return err.strip()


@pytest.mark.parametrize("dx", [1000.0, 1e6])
def test_an_odometry_jump_is_refused_with_file_and_line(tmp_path, capsys, dx):
    log = tmp_path / "jump.clf"
    line = corrupted_log(log, 5, dx)
    assert main(["map", str(log), "--out", str(tmp_path / "o"), "-q", "--preset", "gmapping", "--particles", "2"]) == 2
    err = one_error_line(capsys)
    assert f"jump.clf:{line}: odometry jumps" in err and "input.max_odometry_jump (10 m)" in err
    assert not (tmp_path / "o" / "map.yaml").exists()


def test_the_grid_memory_is_estimated_before_it_is_allocated(tmp_path, capsys):
    """With the jump check off, the map that a pose 1000 km off would need is refused, naming its size."""
    earlier = tmp_path / "o"
    assert main(["map", "--out", str(earlier), "-q", "--preset", "gmapping", "--particles", "2"]) == 0
    before = {p.name: p.read_bytes() for p in earlier.iterdir()}
    log = tmp_path / "jump.clf"
    line = corrupted_log(log, 5, 1e6)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("preset: gmapping\nfilter: {particles: 2}\ninput: {max_odometry_jump: null}\n")
    assert main(["map", str(log), "--out", str(earlier), "-q", "--config", str(cfg)]) == 2
    err = one_error_line(capsys)
    assert re.search(rf"jump\.clf:{line}: the map would need [\d.]+ [GTP]B for the tile tables", err), err
    assert {p.name: p.read_bytes() for p in earlier.iterdir()} == before


@pytest.mark.parametrize("args, message", [
    (["--resolution", "1e-4"], "map.resolution: Input should be greater than or equal to 0.005"),
    (["--export-resolution", "0.0001"], "map.export_resolution"),
    (["--resolution", "nan"], "argument --resolution: not a number: 'nan'"),
    (["--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    (["--particles", "true"], "argument --particles: not an integer: 'true'"),
])
def test_bad_option_values(tmp_path, capsys, args, message):
    try:
        rc = main(["map", "--out", str(tmp_path / "o"), "-q", *args])
    except SystemExit as info:  # argparse's own refusal: usage, then the error
        rc = info.code
    assert rc == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]
    assert not (tmp_path / "o" / "map.yaml").exists()


@pytest.mark.parametrize("content, message", [
    (b"\x89PNG\r\n\x1a\n\0\0", "not a text file"),
    (b"filter:\n  particles: [5\n", "c.yaml:3:1: invalid YAML"),
    (b"filter:\n  particles: true\n", "filter.particles: Input should be a valid integer (got True)"),
    (b"filter:\n  seed: -5\n", "filter.seed"),
])
def test_bad_config_files(tmp_path, capsys, content, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_bytes(content)
    assert main(["map", "--out", str(tmp_path / "o"), "-q", "--config", str(cfg)]) == 2
    assert message in one_error_line(capsys)


# -- precedence: the preset, then the --config file, then the flags --------------------------------


def _config(tmp_path, argv, text=None):
    from coopslam.cli.main import build_parser
    from coopslam.cli.map import config_from_args

    if text is not None:
        (tmp_path / "c.yaml").write_text(text)
        argv = [*argv, "--config", str(tmp_path / "c.yaml")]
    return config_from_args(build_parser().parse_args(["map", *argv]))


def test_a_runs_config_over_another_preset_brings_only_its_changes(tmp_path):
    from coopslam.config import preset

    improved = preset("improved")
    # a config.yaml written by a run: every key, the improved preset's, one changed
    written = improved.updated({"filter": {"particles": 50}}).to_yaml()
    cfg = _config(tmp_path, ["--preset", "gmapping"], written)
    assert cfg == preset("gmapping").updated({"filter": {"particles": 50}})
    assert cfg.preset == "gmapping" and cfg.matcher.kind == "hillclimb" and not cfg.backend.enabled
    # the file unchanged over its own preset is the file; the flags win over both
    assert _config(tmp_path, ["--preset", "improved"], written).filter.particles == 50
    assert _config(tmp_path, [], written) == improved.updated({"filter": {"particles": 50}})
    assert _config(tmp_path, ["--preset", "gmapping", "--particles", "7"], written).filter.particles == 7
    # a file without a preset: every key it sets, over --preset
    cfg = _config(tmp_path, ["--preset", "gmapping"], "matcher: {kind: plicp}\n")
    assert cfg == preset("gmapping").updated({"matcher": {"kind": "plicp"}})
    # a file of the gmapping preset over improved: its change only
    gm = preset("gmapping").updated({"map": {"resolution": 0.1}}).to_yaml()
    assert _config(tmp_path, ["--preset", "improved"], gm) == improved.updated({"map": {"resolution": 0.1}})
