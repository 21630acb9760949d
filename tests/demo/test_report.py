import numpy as np
import pytest

from coopslam.demo.report import comparison_tables, comparison_text, to_map_frame
from coopslam.evaluation.henhouse import AteResult, HenhouseEvaluation, LineResult, QuantityResult
from coopslam.evaluation.truth import HenhouseTruth, TruthLine, TruthQuantity


def truth() -> HenhouseTruth:
    q = TruthQuantity("aisle_width", 0.82, (TruthLine("a", (0, 0), (0, 1)), TruthLine("b", (1, 0), (1, 1))), 1.0)
    return HenhouseTruth((q,), {"aisle_width": 0.82}, (0.0, 0.0, 0.0), np.zeros((0, 4)), (), np.zeros((0, 3)), ())


def evaluation(errors, ate=None) -> HenhouseEvaluation:
    rows = tuple(LineResult(k, 0.82 + e, e) if np.isfinite(e) else LineResult(k, np.nan, np.nan, "no edge")
                 for k, e in zip("ab", errors))
    return HenhouseEvaluation((QuantityResult("aisle_width", 0.82, rows),), ate, ate is not None)


def test_comparison_puts_the_presets_side_by_side():
    evs = {"gmapping": evaluation([0.03, -0.05]), "improved": evaluation([0.01, np.nan])}
    (t,) = comparison_tables(truth(), evs)
    assert t["rows"][0]["gmapping"] == pytest.approx((0.85, 0.03))
    assert t["summary"]["gmapping"]["max"] == pytest.approx(0.05)
    assert t["summary"]["improved"]["measured"] == 1
    text = comparison_text(truth(), evs)
    assert "| 1 | a | 0.850 | +0.030 | 0.830 | +0.010 |" in text
    assert "| 2 | b | 0.770 | -0.050 | - | - |" in text
    assert "mean squared error" in text and "0.001700" in text


def test_map_frame_is_the_inverse_of_the_alignment():
    ate = AteResult(0.0, 0.0, 0.0, 1, 1, yaw=0.3, translation=(1.0, -2.0))
    pts = np.array([[1.0, 2.0], [-3.0, 0.5]])
    m = to_map_frame(evaluation([0.0, 0.0], ate), pts)
    c, s = np.cos(0.3), np.sin(0.3)
    back = m @ np.array([[c, s], [-s, c]]) + np.array([1.0, -2.0])
    np.testing.assert_allclose(back, pts)
    np.testing.assert_allclose(to_map_frame(evaluation([0.0, 0.0]), pts), pts)


def test_path_errors_along_the_ground_truth_after_alignment():
    from coopslam.demo.report import path_errors
    from coopslam.types import Trajectory

    t = np.arange(5.0)
    gt = Trajectory(t, np.column_stack((t, np.zeros(5), np.zeros(5))))  # 1 m a step along x
    est = Trajectory(t, np.column_stack((t, [0.0, 0.1, 0.0, -0.1, 0.0], np.zeros(5))))
    ident = AteResult(0.0, 0.0, 0.0, 5, 5, yaw=0.0, translation=(0.0, 0.0))
    d, e = path_errors(est, gt, ident)
    np.testing.assert_allclose(d, [0, 1, 2, 3, 4])
    np.testing.assert_allclose(e, [0, 0.1, 0, 0.1, 0], atol=1e-12)
    shifted = Trajectory(t, gt.poses + [2.0, -1.0, 0.0])  # the alignment computed here takes a shift out
    np.testing.assert_allclose(path_errors(shifted, gt)[1], 0.0, atol=1e-12)
    assert path_errors(Trajectory(t + 100.0, gt.poses), gt)[0].size == 0  # no pose pairs in time


def test_report_names_the_command_version_configuration_and_files(tmp_path):
    from coopslam.demo.report import write_report

    evs = {"gmapping": evaluation([0.03, -0.05]), "improved": evaluation([0.01, np.nan])}
    runs = {n: {"configuration": f"preset {n}, map.export_resolution 0.025"} for n in evs}
    page = write_report(tmp_path / "report.html", truth(), evs, {}, {"command": "coopslam demo --out x"}, runs,
                        configs={"improved": "preset: improved\nfilter:\n  particles: 30\n"},
                        outputs={"improved/map.yaml": "the map", "sim/truth.yaml": "the truth"}).read_text()
    assert "coopslam demo --out x" in page and "preset gmapping, map.export_resolution 0.025" in page
    assert "<code>improved/config.yaml</code>" in page and "particles: 30" in page
    assert "<a href='improved/map.yaml'>" in page and "<a href='sim/truth.yaml'>" in page
