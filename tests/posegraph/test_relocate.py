"""Every scan located again in the final map: in the synthetic room, scans put a few centimetres off
come back to within millimetres of their true poses, scans turned farther than tracking may correct
come back too, and a match that would move a scan past the relocation's gates is not taken."""

from __future__ import annotations

import numpy as np

from coopslam.config import preset
from coopslam.filter.rbpf import select_match_points
from coopslam.mapping.render import draw_scans
from coopslam.posegraph.relocate import relocate
from coopslam.se2 import compose, relative
from tests.synthetic import SENSOR, scan_at

TRUE = np.array([[-1.8, 1.2, 0.3], [0.2, 0.5, -1.0], [-0.5, -1.4, 2.2], [2.2, -1.2, 1.6], [-2.2, 0.6, -2.6]])


def _setup():
    config = preset("improved")
    scans, match_points = [], []
    for pose in TRUE:
        pts, hit = scan_at(pose, n_beams=360)
        scans.append((SENSOR, pts.astype(np.float32), hit))
        match_points.append((SENSOR, select_match_points(pts, hit, config.matcher).astype(np.float32)))
    return config, draw_scans(scans, TRUE, config.map), match_points


def _assert_all_back(found, stats):
    """Every scan moved, none gated, and each within 5 mm and 3 mrad of its true pose."""
    err = relative(TRUE, found)
    assert stats.scans == stats.moved == len(TRUE) and stats.gated == 0
    assert np.hypot(err[:, 0], err[:, 1]).max() < 0.005
    assert np.abs(err[:, 2]).max() < 0.003


def test_scans_a_few_centimetres_off_come_back_to_their_poses():
    config, maps, match_points = _setup()
    offsets = np.array([[0.04, -0.03, 0.02], [-0.05, 0.02, -0.015], [0.03, 0.04, 0.01], [-0.02, -0.05, -0.02],
                        [0.05, 0.0, 0.025]])
    start = compose(TRUE, offsets)
    _assert_all_back(*relocate(start, match_points, maps, config))


def test_scans_turned_past_the_track_gate_come_back():
    config, maps, match_points = _setup()
    turn = 1.5 * config.filter.track_gate_theta
    assert turn < config.backend.relocate_gate_theta
    start = compose(TRUE, np.array([[0.02, -0.02, s * turn] for s in (1, -1, 1, -1, 1)]))
    _assert_all_back(*relocate(start, match_points, maps, config))


def test_a_match_past_the_relocation_gates_is_not_taken():
    config, maps, match_points = _setup()
    config = config.updated({"backend": {"relocate_gate_xy": 0.02}})
    start = compose(TRUE, np.tile([0.06, -0.04, 0.0], (len(TRUE), 1)))  # 7 cm off: the match moves it farther
    found, stats = relocate(start, match_points, maps, config)
    np.testing.assert_array_equal(found, start)
    assert stats.moved == 0 and stats.gated == len(TRUE)


def test_relocation_climbs_as_deep_as_the_back_end_says_and_as_the_matcher_when_unset():
    config, maps, match_points = _setup()
    start = compose(TRUE, np.tile([0.04, -0.03, 0.02], (len(TRUE), 1)))

    def located(matcher_depth, relocate_depth):
        c = config.updated({"matcher": {"coarse_refinements": matcher_depth},
                            "backend": {"relocate_coarse_refinements": relocate_depth}})
        return relocate(start, match_points, maps, c)[0]

    shallow = located(0, None)
    assert not np.array_equal(shallow, located(3, None))  # the depth changes where a scan ends
    np.testing.assert_array_equal(located(3, 0), shallow)
    np.testing.assert_array_equal(located(0, 3), located(3, None))
