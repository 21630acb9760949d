"""The smoother on two laps of the synthetic room: it leaves a right trajectory where it is, and takes
out a pose the filter put off by a jump that its neighbours and the scans contradict."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import preset
from coopslam.posegraph.graph import edge_errors
from coopslam.posegraph.smoother import LOCAL, LOOP, PRIOR, STEP, constraints, smooth
from coopslam.se2 import wrap_angle
from tests.synthetic import SENSOR, scan_at

N_LAP = 20


def _laps() -> np.ndarray:
    """Two laps of a circle (radius 0.7 m, centre (-0.1, 0.3)) through the room, heading along it."""
    a = np.linspace(0.0, 4.0 * np.pi, 2 * N_LAP, endpoint=False)
    return np.column_stack((-0.1 + 0.7 * np.cos(a), 0.3 + 0.7 * np.sin(a), wrap_angle(a + np.pi / 2)))


@pytest.fixture(scope="module")
def scans():
    out = []
    for pose in _laps():
        pts, hit = scan_at(pose, n_beams=360)
        out.append((SENSOR, pts, hit))
    return out


def _config():
    return preset("improved").updated({"smoother": {"enabled": True, "submap_nodes": 4, "min_gap_nodes": 10,
                                                    "radius": 3.0}})


def test_a_right_trajectory_stays(scans):
    true = _laps()
    new, rep = smooth(scans, true, _config())
    assert rep.loop_edges > 0 and rep.local_edges > len(true) - 1  # steps and submap matches both
    assert np.hypot(*(new[:, :2] - true[:, :2]).T).max() < 0.01
    assert np.abs(wrap_angle(new[:, 2] - true[:, 2])).max() < 0.003


def test_a_jumped_pose_is_taken_back(scans):
    true = _laps()
    bad = true.copy()
    k = 30  # in the second lap: the scans of the first lie near
    bad[k, 2] += 0.04  # 2.3 degrees off, as a particle that snapped onto old structure
    bad[k, :2] += [0.05, -0.03]
    new, rep = smooth(scans, bad, _config())
    assert abs(wrap_angle(new[k, 2] - true[k, 2])) < 0.005
    assert np.hypot(*(new[k, :2] - true[k, :2])) < 0.015
    others = np.arange(len(true)) != k
    assert np.hypot(*(new[others, :2] - true[others, :2]).T).max() < 0.015


def test_a_prior_holds_the_poses_where_the_filter_put_them(scans):
    """With prior_sigma the poses are held to the filter's: tight, the jumped pose stays where it was
    put; the improved preset's weak hold leaves the correction; None holds nothing."""
    true = _laps()
    bad = true.copy()
    k = 30
    bad[k, 2] += 0.04
    bad[k, :2] += [0.05, -0.03]
    assert _config().smoother.prior_sigma == (1.0, 0.05)
    _, rep = smooth(scans, bad, _config().updated({"smoother": {**_config().smoother.model_dump(),
                                                                "prior_sigma": None}}))
    assert rep.prior_edges == 0
    held = _config().updated({"smoother": {**_config().smoother.model_dump(), "prior_sigma": (1e-4, 1e-5)}})
    new, rep = smooth(scans, bad, held)
    assert rep.prior_edges == len(true) - 1
    assert np.abs(new - bad).max() < 1e-3  # the matches' pull (a few cm) is held to below a mm
    weak = _config().updated({"smoother": {**_config().smoother.model_dump(), "prior_sigma": (3.0, 0.05)}})
    new, _ = smooth(scans, bad, weak)
    assert abs(wrap_angle(new[k, 2] - true[k, 2])) < 0.005  # a weak one leaves the correction
    assert np.hypot(*(new[k, :2] - true[k, :2])) < 0.015


def test_too_few_scans_for_two_submaps_are_left_alone(scans):
    true = _laps()[:3]
    new, rep = smooth(scans[:3], true, _config())
    np.testing.assert_array_equal(new, true)
    assert rep.submaps == 1 and rep.loop_edges == 0


def test_a_jump_past_the_heading_gate_stays(scans):
    """A pose turned 4 degrees, past max_correction_theta (0.05 rad): no match of its scan counts, and
    the filter's steps and the prior keep it where the filter put it; the other poses stay right."""
    true = _laps()
    bad = true.copy()
    k = 30
    bad[k, 2] += 0.07
    c = constraints(scans, bad, _config())
    matched = (c.kind == LOCAL) | (c.kind == LOOP)
    assert matched.any() and not (matched & (c.edges.b == k)).any()
    new, _ = smooth(scans, bad, _config())
    assert abs(wrap_angle(new[k, 2] - true[k, 2])) > 0.04
    others = np.arange(len(true)) != k
    assert np.hypot(*(new[others, :2] - true[others, :2]).T).max() < 0.015


def test_constraints_are_the_graph_smooth_solves(scans):
    """constraints() gives the edges smooth() solves, by kind: a step and a prior per pose after the first,
    the matches as the report counts them; at the true poses a step has no error and a match little."""
    true = _laps()
    c = constraints(scans, true, _config())
    _, rep = smooth(scans, true, _config())
    n = np.bincount(c.kind, minlength=4)
    assert n[STEP] == n[PRIOR] == rep.prior_edges == len(true) - 1
    assert n[STEP] + n[LOCAL] == rep.local_edges and n[LOCAL] > 0
    assert n[LOOP] == rep.loop_edges + rep.loop_outliers > 0 and c.rejected == rep.loop_rejected
    e, _, _ = edge_errors(true, c.edges)
    assert np.abs(e[c.kind == STEP]).max() < 1e-12
    match = (c.kind == LOCAL) | (c.kind == LOOP)
    assert np.hypot(*e[match, :2].T).max() < 0.02 and np.abs(e[match, 2]).max() < 0.01
