"""``coopslam demo`` end to end on the tiny house."""

from __future__ import annotations

import json

from coopslam.cli.main import main


def test_demo_end_to_end_tiny(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--size", "tiny", "--particles", "8"]) == 0
    captured = capsys.readouterr()
    assert "[1/6] simulating" in captured.err and "[6/6] writing the report" in captured.err
    assert "gmapping:" in captured.out and "improved:" in captured.out and "improved-no-loops:" in captured.out
    assert "mapping with preset improved and the back end" in captured.err
    assert "mapping with preset improved without the back end" in captured.err
    for name in ("maps.png", "path_errors.png", "tables.md", "tables.txt", "evaluation.json", "report.html",
                 "errors_house_length.png", "errors_aisle_width.png", "errors_row_length.png",
                 "sim/henhouse.clf", "sim/truth.yaml", "gmapping/map.yaml", "improved/map.yaml",
                 "improved/trajectory.tum", "improved-no-loops/map.yaml"):
        assert (out / name).is_file(), name
    ev = json.loads((out / "evaluation.json").read_text())
    assert set(ev) == {"gmapping", "improved", "improved-no-loops"}
    assert json.loads((out / "improved" / "report.json").read_text())["backend"]["nodes"] > 0
    assert json.loads((out / "improved-no-loops" / "report.json").read_text())["backend"] is None
    for preset in ev.values():
        assert preset["ate"]["matched"] > 100 and preset["ate"]["rmse"] < 0.5
        for q in preset["quantities"]:
            assert q["measured"] >= q["total"] // 2
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 5
    assert "Cage-row length" in page and "gmapping error (m)" in page
    md = (out / "tables.md").read_text()
    assert md.count("### ") == 3 and md.count("max abs error") == 3
