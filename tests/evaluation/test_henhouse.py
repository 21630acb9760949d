import dataclasses

import numpy as np
import pytest

from coopslam.datasets.carmen import CarmenLog
from coopslam.evaluation.henhouse import ate, evaluate_henhouse, format_tables, rigid_align_2d
from coopslam.evaluation.truth import read_truth
from coopslam.io.tum import read_tum
from coopslam.se2 import compose
from coopslam.sim.params import SimulationParams
from coopslam.sim.run import simulate_henhouse
from coopslam.sim.truthmap import map_from_scans
from coopslam.types import Trajectory

RES = 0.05


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny simulated house, its scans and ground truth, and the map made from the true poses."""
    res = simulate_henhouse(SimulationParams.preset("tiny"), tmp_path_factory.mktemp("tiny"), 0)
    scans = list(CarmenLog(res.log))
    gt = read_tum(res.groundtruth)
    return read_truth(res.truth), scans, gt, map_from_scans(gt.poses, scans, RES)


def test_rigid_alignment_recovers_a_known_motion():
    rng = np.random.default_rng(0)
    src = rng.uniform(-5, 5, (50, 2))
    yaw, t = 0.3, np.array([1.5, -2.0])
    c, s = np.cos(yaw), np.sin(yaw)
    dst = src @ np.array([[c, s], [-s, c]]) + t
    got_yaw, got_t = rigid_align_2d(src, dst)
    assert got_yaw == pytest.approx(yaw)
    np.testing.assert_allclose(got_t, t, atol=1e-12)
    one_yaw, one_t = rigid_align_2d(src[:1], dst[:1])
    assert one_yaw == 0.0
    np.testing.assert_allclose(src[0] + one_t, dst[0])


def test_ate_is_the_residual_after_alignment():
    rng = np.random.default_rng(1)
    n = 400
    stamps = np.arange(n) * 0.1
    gt_pos = np.column_stack((np.linspace(0, 30, n), np.sin(np.linspace(0, 6, n))))
    gt = Trajectory(stamps, np.column_stack((gt_pos, np.zeros(n))))
    moved = compose(np.array([2.0, -1.0, 0.4]), gt.poses)
    assert ate(Trajectory(stamps, moved), gt).rmse == pytest.approx(0.0, abs=1e-9)
    noisy = moved.copy()
    noisy[:, :2] += rng.normal(0, 0.05, (n, 2))
    res = ate(Trajectory(stamps + 0.01, noisy), gt)
    assert res.matched == n and res.rmse == pytest.approx(0.05 * np.sqrt(2), rel=0.15)
    assert np.rad2deg(res.yaw) == pytest.approx(np.rad2deg(-0.4), abs=0.2)
    assert ate(Trajectory(stamps + 1.0, moved), Trajectory(stamps[:5], gt.poses[:5])) is None


def test_map_from_ground_truth_poses_scores_near_zero(tiny):
    truth, _, gt, m = tiny
    ev = evaluate_henhouse(truth, m, gt, gt)
    assert [q.name for q in ev.quantities] == ["house_length", "aisle_width", "row_length"]
    for q in ev.quantities:
        assert q.n_measured == len(q.lines) >= 4
        assert q.max_abs_error <= RES
        assert q.rmse <= 0.6 * RES
    assert ev.ate.rmse == pytest.approx(0.0, abs=1e-9)


def test_lines_follow_the_map_frame_through_the_trajectory_alignment(tiny):
    truth, scans, gt, _ = tiny
    # A SLAM run that started in another frame: map and trajectory both moved by T.
    T = np.array([0.3, -0.2, np.deg2rad(4.0)])
    moved = compose(T, gt.poses)
    m = map_from_scans(moved, scans, RES)
    traj = Trajectory(gt.stamps, moved)
    aligned = evaluate_henhouse(truth, m, traj, gt)
    assert np.rad2deg(aligned.ate.yaw) == pytest.approx(-4.0, abs=1e-6)
    for q in aligned.quantities:
        assert q.n_measured == len(q.lines)
        assert q.max_abs_error <= 1.5 * RES  # faces at 4° to the grid
    plain = evaluate_henhouse(truth, m, traj, gt, align_lines=False)
    worst = max(q.max_abs_error if q.n_measured == len(q.lines) else np.inf for q in plain.quantities)
    assert worst > 0.1


def test_error_is_measured_minus_true(tiny):
    truth, _, _, m = tiny
    q0 = truth.quantity("house_length")
    wrong = dataclasses.replace(truth, quantities=(dataclasses.replace(q0, true_length=q0.true_length + 0.2),))
    q = evaluate_henhouse(truth, m).quantity("house_length")
    qw = evaluate_henhouse(wrong, m).quantity("house_length")
    np.testing.assert_allclose(qw.errors, q.errors - 0.2)
    assert qw.max_abs_error == pytest.approx(np.max(np.abs(q.errors - 0.2)))
    assert qw.mse == pytest.approx(np.mean((q.errors - 0.2) ** 2))


def test_lines_the_map_cannot_answer_are_reported_not_raised(tiny):
    truth, _, _, m = tiny
    empty = dataclasses.replace(m, occupancy=np.full(m.shape, np.nan))
    ev = evaluate_henhouse(truth, empty)
    for q in ev.quantities:
        assert q.n_measured == 0 and np.isnan(q.max_abs_error)
        # Aisle widths end where the free space does: an unknown map has none.
        why = "lies in an obstacle" if truth.quantity(q.name).unknown == 1.0 else "no edge"
        assert all(why in r.note for r in q.lines)
    text = format_tables(ev)
    assert "0 of" in text and "no edge" in text


def test_tables_list_every_measurement(tiny):
    truth, _, gt, m = tiny
    ev = evaluate_henhouse(truth, m, gt, gt)
    text = format_tables(ev, "tiny")
    assert text.startswith("tiny\n")
    for title in ("House length", "Aisle width (cage distance)", "Cage-row length", "ATE after rigid alignment"):
        assert title in text
    n_lines = sum(len(q.lines) for q in truth.quantities)
    assert text.count("max |error|") == 3
    assert sum(1 for line in text.splitlines() if line.strip()[:1].isdigit()) == n_lines
    d = ev.as_dict()
    assert d["quantities"][0]["total"] == len(truth.quantities[0].lines)
    assert d["ate"]["matched"] == len(gt)


def test_a_line_beside_a_face_gets_a_band_that_stays_off_it(tiny):
    # cage-row lines run 0.15 m inside a row, beside its long faces: a 0.4 m band would reach across
    # the face and measure along it; the band keeps to CLEARANCE_SHARE of the clearance instead
    from coopslam.evaluation.henhouse import BAND_WIDTH, CLEARANCE_SHARE, _clearance

    truth = tiny[0]
    rows = next(q for q in truth.quantities if q.name == "row_length")
    near = [ln for ln in rows.lines if ln.label.endswith("y0.15")]
    assert near
    for ln in near:
        c = _clearance(truth, ln.p_from, ln.p_to)
        assert c == pytest.approx(0.15, abs=0.01)
        assert 2 * CLEARANCE_SHARE * c < BAND_WIDTH
    houses = next(q for q in truth.quantities if q.name == "house_length")
    centre = next(ln for ln in houses.lines if ln.label.endswith("y+0.00"))
    assert _clearance(truth, centre.p_from, centre.p_to) > 0.3  # mid-aisle: the full band
