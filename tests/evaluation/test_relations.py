"""The relations metric on synthetic trajectories with hand-computed errors, and relations files."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from coopslam.errors import InputError
from coopslam.evaluation.relations import Relations, evaluate_relations, nearest_index, read_relations
from coopslam.io.tum import read_tum
from coopslam.se2 import compose, relative
from coopslam.types import Trajectory

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "eval"
from tests.shared import DATA as SHARED, needs_data


def truth(n: int = 200, seed: int = 0) -> Trajectory:
    """A wandering ground-truth path, one pose every 0.1 s from t = 1000 s."""
    rng = np.random.default_rng(seed)
    steps = np.column_stack((rng.uniform(0.0, 0.2, n), rng.normal(0, 0.02, n), rng.normal(0, 0.1, n)))
    poses = [np.zeros(3)]
    for s in steps[1:]:
        poses.append(compose(poses[-1], s))
    return Trajectory(1000.0 + 0.1 * np.arange(n), np.array(poses))


def relations_of(traj: Trajectory, pairs: np.ndarray) -> Relations:
    i, j = pairs[:, 0], pairs[:, 1]
    return Relations(traj.stamps[i], traj.stamps[j], relative(traj.poses[i], traj.poses[j]))


def pairs(n: int, m: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n - 20, m)
    return np.column_stack((i, i + rng.integers(1, 20, m)))


def test_perfect_trajectory_has_zero_error():
    gt = truth()
    res = evaluate_relations(gt, relations_of(gt, pairs(len(gt), 300)))
    assert res.matched == res.total == 300
    assert res.trans_mean == pytest.approx(0.0, abs=1e-12) and res.rot_mean_deg == pytest.approx(0.0, abs=1e-9)
    assert res.trans_errors.shape == res.rot_errors_deg.shape == (300,)


def test_metric_is_invariant_to_a_rigid_transform_of_the_estimate():
    gt = truth()
    moved = Trajectory(gt.stamps, compose(np.array([5.0, -3.0, 2.0]), gt.poses))
    res = evaluate_relations(moved, relations_of(gt, pairs(len(gt), 300)))
    assert res.trans_mean == pytest.approx(0.0, abs=1e-9) and res.rot_mean_deg == pytest.approx(0.0, abs=1e-9)


def test_constant_heading_bias_of_each_pose():
    # Positions right, every heading off by b: the relative yaw is unchanged, the relative translation
    # (length d) is seen rotated by -b, so its error is 2 d sin(b / 2).
    gt = truth()
    b = math.radians(3.0)
    est = Trajectory(gt.stamps, gt.poses + np.array([0.0, 0.0, b]))
    p = pairs(len(gt), 200)
    res = evaluate_relations(est, relations_of(gt, p))
    d = np.hypot(*(gt.poses[p[:, 1], :2] - gt.poses[p[:, 0], :2]).T)
    np.testing.assert_allclose(res.trans_errors, 2 * d * math.sin(b / 2), atol=1e-12)
    np.testing.assert_allclose(res.rot_errors_deg, 0.0, atol=1e-9)
    assert res.trans_mean == pytest.approx(np.mean(2 * d * math.sin(b / 2)))


def test_heading_drift_gives_rotational_error_proportional_to_time():
    # est yaw = true yaw + c t (a gyro bias of c rad/s): each relation's yaw error is c (t2 - t1).
    gt = truth()
    c = math.radians(2.0)  # deg/s
    est = Trajectory(gt.stamps, gt.poses + np.column_stack((0 * gt.stamps, 0 * gt.stamps, c * (gt.stamps - 1000.0))))
    p = pairs(len(gt), 200)
    res = evaluate_relations(est, relations_of(gt, p))
    np.testing.assert_allclose(res.rot_errors_deg, 2.0 * 0.1 * (p[:, 1] - p[:, 0]), atol=1e-8)


def test_square_fixture_hand_computed():
    res = evaluate_relations(read_tum(FIXTURES / "square.tum"), read_relations(FIXTURES / "square.relations"))
    assert (res.matched, res.total) == (4, 5)
    np.testing.assert_array_equal(res.matched_mask, [True, True, True, True, False])
    np.testing.assert_allclose(res.trans_errors, [0, 0, 0.1, 0], atol=1e-9)
    np.testing.assert_allclose(res.rot_errors_deg, [0, 0, 0, 2.0], atol=1e-9)
    assert res.trans_mean == pytest.approx(0.025) and res.trans_std == pytest.approx(0.05)  # n - 1
    assert res.rot_mean_deg == pytest.approx(0.5) and res.rot_std_deg == pytest.approx(1.0)


def test_relations_beyond_max_dt_are_not_counted():
    gt = Trajectory([0.0, 1.0, 2.0, 3.0], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    rel = Relations(
        [0.05, 0.0, 1.15, 0.0, -0.2],
        [1.0, 2.92, 2.0, 5.0, 1.0],
        [[1, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0], [1, 0, 0]],
    )
    res = evaluate_relations(gt, rel)
    np.testing.assert_array_equal(res.matched_mask, [True, True, False, False, False])
    assert res.matched == 2 and res.total == 5
    np.testing.assert_allclose(res.trans_errors, [0.0, 1.0])  # 0.0 -> 2.92 matches poses 0 and 3, 3 m apart
    wide = evaluate_relations(gt, rel, max_dt=0.25)
    assert wide.matched == 4


def test_yaw_error_wraps():
    gt = Trajectory([0.0, 1.0], [[0, 0, 0], [1, 0, math.radians(179.0)]])
    rel = Relations([0.0], [1.0], [[1.0, 0.0, math.radians(-179.0)]])
    assert evaluate_relations(gt, rel).rot_errors_deg[0] == pytest.approx(2.0)


def test_unsorted_trajectory_is_handled():
    gt = truth(50)
    p = pairs(50, 40)
    order = np.random.default_rng(3).permutation(50)
    shuffled = Trajectory(gt.stamps[order], gt.poses[order])
    assert evaluate_relations(shuffled, relations_of(gt, p)).trans_mean == pytest.approx(0.0, abs=1e-12)


def test_nearest_index():
    idx, dt = nearest_index(np.array([0.0, 1.0, 2.0]), np.array([-1.0, 0.4, 0.6, 1.04, 0.96, 7.0, 1.5]))
    np.testing.assert_array_equal(idx, [0, 0, 1, 1, 1, 2, 1])
    np.testing.assert_allclose(dt, [1.0, 0.4, 0.4, 0.04, 0.04, 5.0, 0.5])


def test_no_match_and_single_match():
    gt = Trajectory([0.0, 1.0], [[0, 0, 0], [1, 0, 0]])
    none = evaluate_relations(gt, Relations([50.0], [51.0], [[1, 0, 0]]))
    assert none.matched == 0 and math.isnan(none.trans_mean) and none.as_dict()["trans_mean"] is None
    one = evaluate_relations(gt, Relations([0.0], [1.0], [[1, 0.5, 0]]))
    assert one.matched == 1 and one.trans_mean == pytest.approx(0.5) and math.isnan(one.trans_std)


def test_vectorized_on_many_relations():
    gt = truth(2000)
    rel = relations_of(gt, pairs(2000, 200_000))
    t0 = time.perf_counter()
    res = evaluate_relations(gt, rel)
    assert time.perf_counter() - t0 < 2.0  # a Python loop over 200k relations takes far longer
    assert res.matched == 200_000


def test_read_relations(tmp_path):
    (tmp_path / "r.relations").write_text("# c\n\n1.0 2.0 0.5 -0.5 0 0 0 0.25\n3 4 1 1 0 0.1 0.2 -0.5\n")
    rel = read_relations(tmp_path / "r.relations")
    assert len(rel) == 2
    np.testing.assert_array_equal(rel.t1, [1.0, 3.0])
    np.testing.assert_array_equal(rel.motion, [[0.5, -0.5, 0.25], [1, 1, -0.5]])


@pytest.mark.parametrize(
    ("text", "line", "match"),
    [
        ("1 2 0 0 0 0 0 0\n1 2 0 0 0 0 0\n", 2, "8 fields"),
        ("1 2 0 0 0 0 0 0\n\n1 2 x 0 0 0 0 0\n", 3, "non-numeric"),
        ("1 2 0 0 0 0 0 inf\n", 1, "non-finite"),
        (None, 1, "not a text file"),
    ],
)
def test_bad_relations_files(tmp_path, text, line, match):
    path = tmp_path / "r.relations"
    if text is None:
        path.write_bytes(b"\xff\xfe\x00bin")
    else:
        path.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        read_relations(path)
    assert info.value.line == line and info.value.source == str(path)
    (tmp_path / "empty").write_text("# none\n")
    with pytest.raises(InputError, match="no relations"):
        read_relations(tmp_path / "empty")


@pytest.mark.shared
@needs_data("freiburg")
@pytest.mark.parametrize(("name", "count"), [("intel", 2984), ("aces", 1279), ("mit-csail", 1172)])
def test_benchmark_relations_files(name, count):
    rel = read_relations(SHARED / "freiburg" / f"{name}.relations")
    assert len(rel) == count
    assert np.all(rel.t2 > rel.t1 - 1e3) and np.all(np.abs(rel.motion[:, 2]) <= math.pi + 1e-6)
