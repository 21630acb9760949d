"""``coopslam eval relations``: text and JSON output, exit codes, one-line errors, the metric slot."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import pytest

from coopslam.cli.main import main

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "eval"
TUM = str(FIXTURES / "square.tum")
REL = str(FIXTURES / "square.relations")


def test_relations_text_output(capsys):
    assert main(["eval", "relations", TUM, REL]) == 0
    out = capsys.readouterr().out
    assert "4 of 5 matched" in out
    assert "0.0250 ± 0.0500 m" in out
    assert "0.500 ± 1.000 deg" in out


def test_relations_json_output(capsys):
    assert main(["eval", "relations", TUM, REL, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["matched"] == 4 and data["total"] == 5
    assert data["trans_mean"] == pytest.approx(0.025) and data["trans_std"] == pytest.approx(0.05)
    assert data["rot_mean_deg"] == pytest.approx(0.5) and data["rot_std_deg"] == pytest.approx(1.0)


def test_max_dt_option(capsys):
    assert main(["eval", "relations", TUM, REL, "--max-dt", "0.6", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["matched"] == 5


def test_malformed_trajectory_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.tum"
    bad.write_text("# x\n100.0 0 0 0 0 0 0 1\n101.0 1 0 zero 0 0 0 1\n")
    assert main(["eval", "relations", str(bad), REL]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("coopslam eval: error: ") and f"{bad}:3:" in lines[0]
    assert "Traceback" not in captured.err


def test_malformed_relations_and_no_match_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.relations"
    bad.write_text("100 101 1 0 0 0 0\n")
    assert main(["eval", "relations", TUM, str(bad)]) == 2
    assert f"{bad}:1:" in capsys.readouterr().err
    far = tmp_path / "far.relations"
    far.write_text("5 6 1 0 0 0 0 0\n")
    assert main(["eval", "relations", TUM, str(far)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no relation" in err


def test_eval_needs_a_metric(capsys):
    with pytest.raises(SystemExit) as info:
        main(["eval"])
    assert info.value.code == 2


def test_other_metric_modules_plug_in(monkeypatch, capsys):
    # A module coopslam/cli/eval_henhouse.py with register(subparsers) adds ``eval henhouse``.
    fake = types.ModuleType("coopslam.cli.eval_henhouse")

    def register(metrics):
        p = metrics.add_parser("henhouse")
        p.set_defaults(func=lambda args: print("henhouse ran") or 0)

    fake.register = register
    monkeypatch.setitem(sys.modules, "coopslam.cli.eval_henhouse", fake)
    assert main(["eval", "henhouse"]) == 0
    assert "henhouse ran" in capsys.readouterr().out


@pytest.mark.parametrize("value, message", [
    ("-1", "argument --max-dt: must be > 0, got -1"),
    ("0", "argument --max-dt: must be > 0, got 0"),
    ("nan", "argument --max-dt: not a number: 'nan'"),
    ("inf", "argument --max-dt: not a finite number: 'inf'"),
    ("soon", "argument --max-dt: not a number: 'soon'"),
])
def test_bad_max_dt_is_refused_and_nan_is_not_a_number(capsys, value, message):
    with pytest.raises(SystemExit) as info:
        main(["eval", "relations", TUM, REL, "--max-dt", value])
    assert info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith(message)


def test_a_byte_order_mark_in_the_trajectory_and_relations(tmp_path, capsys):
    tum, rel = tmp_path / "bom.tum", tmp_path / "bom.relations"
    tum.write_bytes(b"\xef\xbb\xbf" + Path(TUM).read_bytes())
    rel.write_bytes(b"\xef\xbb\xbf" + Path(REL).read_bytes())
    assert main(["eval", "relations", str(tum), str(rel)]) == 0
    assert "4 of 5 matched" in capsys.readouterr().out
