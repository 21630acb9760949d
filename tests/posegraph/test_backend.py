"""The loop-closing back end on the synthetic room: two laps, the filter's chain drifting on the second;
the back end finds the first lap's submaps again, confirms the matches, and takes the drift out. A match
nothing agrees with is never used, and along a corridor a match holds only across it."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import preset
from coopslam.posegraph.backend import Backend
from coopslam.posegraph.loops import LoopMatch, LoopSearch
from coopslam.posegraph.submaps import draw_submap
from coopslam.se2 import compose, relative, wrap_angle
from tests.synthetic import SENSOR, scan_at

N_LAP = 24


def _laps() -> np.ndarray:
    """Two laps of a circle (radius 0.8 m, centre (-0.1, 0.3)) through the room, heading along it."""
    a = np.linspace(0.0, 4.0 * np.pi, 2 * N_LAP, endpoint=False)
    return np.column_stack((-0.1 + 0.8 * np.cos(a), 0.3 + 0.8 * np.sin(a), wrap_angle(a + np.pi / 2)))


def _drifted(true: np.ndarray) -> np.ndarray:
    """The chain a drifting filter gives: every step of the second lap 3 cm longer and 0.8 deg turned."""
    steps = relative(true[:-1], true[1:])
    steps[N_LAP - 1:, 0] += 0.03
    steps[N_LAP - 1:, 2] += np.radians(0.8)
    chain = [true[0]]
    for s in steps:
        chain.append(compose(chain[-1], s))
    return np.array(chain)


def _config(**over):
    # step_sigma: what the drifted chain's steps are off by (far more than the filter's in a hen house)
    return preset("improved").updated({"backend": {"enabled": True, "submap_nodes": 4, "loop_min_gap_nodes": 8,
                                                   "loop_radius": 3.0, "optimize_every": 4,
                                                   "step_sigma": (0.03, 0.005, float(np.radians(0.8))), **over}})


@pytest.fixture(scope="module")
def scans():
    out = []
    for pose in _laps():
        pts, hit = scan_at(pose, n_beams=360)
        out.append((SENSOR, pts.astype(np.float32), hit))
    return out


def _run(scans, chain, config):
    """The back end fed node by node; returns the live pose of the last node before the end, and the result."""
    be = Backend(config)
    for k in range(len(chain)):
        be.add_node(scans[k], chain[: k + 1])
    return be.correct(chain[-1]), be.finish(chain)


def test_the_second_lap_drift_is_taken_out(scans):
    true = _laps()
    chain = _drifted(true)
    err = lambda p: np.hypot(*(p[:, :2] - true[:, :2]).T)  # noqa: E731
    assert err(chain).max() > 0.25  # the chain ends well off the first lap
    live, res = _run(scans, chain, _config())
    rep = res.report
    assert rep["loops"]["confirmed"] >= 4 and rep["loops"]["kept"] >= 4
    assert rep["solves_while_mapping"] >= 1
    assert err(res.poses).max() < 0.05 and np.median(err(res.poses)) < 0.02  # from 0.25 m and more
    assert np.abs(wrap_angle(res.poses[:, 2] - true[:, 2])).max() < np.radians(1.5)
    assert rep["largest_correction_m"] > 0.1
    # while mapping, the live pose of the last node is already corrected (by the last solution)
    assert np.hypot(*(live[:2] - true[-1, :2])) < 0.5 * err(chain)[-1]


def test_the_same_input_gives_the_same_poses(scans):
    chain = _drifted(_laps())
    a = _run(scans, chain, _config())[1].poses
    b = _run(scans, chain, _config())[1].poses
    np.testing.assert_array_equal(a, b)


def test_searching_candidates_on_threads_changes_nothing(scans, monkeypatch):
    """A node's candidate submaps searched on a pool of threads or one after another: the same loops and poses."""
    from coopslam.posegraph import loops

    chain = _drifted(_laps())
    runs = []
    for threads in (1, 4):
        monkeypatch.setattr(loops.numba, "get_num_threads", lambda t=threads: t)
        be = Backend(_config())
        for k in range(len(chain)):
            be.add_node(scans[k], chain[: k + 1])
        assert (be.search._pool is not None) == (threads > 1)  # several candidates at once did come up
        res = be.finish(chain)
        runs.append((res.poses, [(lp.a, lp.b) for lp in res.loops], res.report["loops"]["searched"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1:] == runs[1][1:] and runs[0][1]


def test_a_match_no_other_agrees_with_is_not_used():
    """A wrong match (1 m off) among right ones: the right ones confirm each other, the wrong one never."""
    search = LoopSearch(_config())
    true = _laps()
    chain, travel = true, np.r_[0.0, np.cumsum(np.hypot(*np.diff(true[:, :2], axis=0).T))]
    info = np.eye(3) * 1e4

    def match(a, b, off=np.zeros(3)):
        return LoopMatch(0, a, b, compose(relative(true[a], true[b]), off), info, 0.9)

    assert search._confirm(match(2, 30), chain, travel) == []  # alone: not yet
    wrong = match(3, 31, np.array([1.0, 0.0, 0.0]))
    assert search._confirm(wrong, chain, travel) == []  # disagrees with the first
    got = search._confirm(match(2, 32), chain, travel)
    assert len(got) == 2 and all(m is not wrong for m in got)  # the right pair, confirmed together
    assert wrong not in search._confirm(match(4, 33), chain, travel)


def test_a_corridor_match_holds_only_across_it():
    """Two long parallel walls: a match there says nothing along them, so its information has no
    component along the corridor (the search's position along it is a guess)."""
    walls = np.array([(-20.0, -1.0, 20.0, -1.0), (-20.0, 1.0, 20.0, 1.0)])
    cfg = _config()
    poses = np.column_stack((np.linspace(-1.0, 1.0, 4), np.zeros(4), np.zeros(4)))
    scans = []
    for p in poses:
        pts, hit = scan_at(p, n_beams=360, max_range=6.0, segments=walls)
        scans.append((SENSOR, pts.astype(np.float32), hit))
    bc = cfg.backend
    sub = draw_submap(0, np.arange(4), scans, poses, cfg.map, bc.search_resolution, bc.search_sigma,
                      bc.search_radius, bc.search_depth)
    pts, hit = scan_at(np.array([0.3, 0.05, 0.02]), n_beams=360, max_range=6.0, segments=walls)
    search = LoopSearch(cfg)
    m = search._verify(sub, 10, np.array([0.3, 0.05, 0.02]), SENSOR, pts[hit], 0.9)
    assert m is not None
    heading = compose(sub.anchor_pose, m.z)[2]  # the edge's frame is the matched pose's
    along = np.array([np.cos(heading), -np.sin(heading), 0.0])  # the corridor's axis, in that frame
    assert along @ m.info @ along < 1e-6 * m.info[1, 1]
    assert m.info[1, 1] > 100.0 and m.info[2, 2] > 100.0  # across and in heading it holds


def _search_once(scans_in, poses_in, node_pose, node_scan, cfg):
    """One node searched in the one submap drawn from ``scans_in`` at ``poses_in``; returns (matches, stats)."""
    bc = cfg.backend
    sub = draw_submap(0, np.arange(len(poses_in)), scans_in, poses_in, cfg.map, bc.search_resolution,
                      bc.search_sigma, bc.search_radius, bc.search_depth)
    search = LoopSearch(cfg)
    n = len(poses_in) + bc.loop_min_gap_nodes
    poses = {k: p for k, p in enumerate(poses_in)} | {n: node_pose}
    chain = np.array([poses.get(k, node_pose) for k in range(n + 1)])
    travel = np.r_[np.zeros(n), 10.0]  # 10 m travelled from the submap to the node: a window of 1.5 m
    found = search.search(n, node_scan, chain, [sub], chain, travel)
    return found, search.stats


def _posts(spacing: float) -> np.ndarray:
    """Square posts (0.1 m) every ``spacing`` metres along y = -1 and y = +1: a place that repeats."""
    out = []
    for x in np.arange(-12.0, 12.01, spacing):
        for y in (-1.0, 1.0):
            out += [(x - 0.05, y - 0.05, x + 0.05, y - 0.05), (x + 0.05, y - 0.05, x + 0.05, y + 0.05),
                    (x + 0.05, y + 0.05, x - 0.05, y + 0.05), (x - 0.05, y + 0.05, x - 0.05, y - 0.05)]
    return np.array(out)


def test_a_place_that_repeats_is_not_a_loop():
    """Posts every 1.2 m: the scan fits one post spacing along as well as where it was taken, so the
    search's best is not unique and the match is not made (the adjacent aisle of a hen house)."""
    cfg = _config()
    world = _posts(1.2)
    poses = np.column_stack((np.linspace(-0.6, 0.6, 4), np.zeros(4), np.zeros(4)))
    scans_in = [(SENSOR, *(lambda ph: (ph[0].astype(np.float32), ph[1]))(scan_at(p, 720, 6.0, segments=world)))
                for p in poses]
    node = np.array([0.2, 0.02, 0.01])
    pts, hit = scan_at(node, 720, 6.0, segments=world)
    found, stats = _search_once(scans_in, poses, node, (SENSOR, pts.astype(np.float32), hit), cfg)
    assert stats.searched == 1 and stats.ambiguous == 1 and stats.found == 0 and not found


def test_a_scan_where_the_submap_saw_nothing_is_not_searched():
    """The submap's scans saw only 1 m around them; a node 2 m away within the room sees walls the
    submap never observed: the submap does not cover it and is not searched. From inside it is searched."""
    cfg = _config()
    poses = np.column_stack((np.linspace(-2.4, -2.1, 4), np.full(4, 1.8), np.zeros(4)))
    scans_in = [(SENSOR, *(lambda ph: (ph[0].astype(np.float32), ph[1]))(scan_at(p, 360, 1.0))) for p in poses]
    node = np.array([0.0, 1.6, 0.0])
    pts, hit = scan_at(node, 360, 8.0)
    _, stats = _search_once(scans_in, poses, node, (SENSOR, pts.astype(np.float32), hit), cfg)
    assert stats.searched == 1 and stats.not_covered == 1
    inside = np.array([-2.3, 1.8, 0.0])
    pts, hit = scan_at(inside, 360, 1.0)
    _, stats = _search_once(scans_in, poses, inside, (SENSOR, pts.astype(np.float32), hit), cfg)
    assert stats.searched == 1 and stats.not_covered == 0
