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
