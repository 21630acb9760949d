"""The pose graph's least squares: its Jacobians against finite differences, and small graphs whose
solution is known."""

from __future__ import annotations

import numpy as np

from coopslam.posegraph.graph import Edges, _Normal, edge_errors, information_in_pose_frame, optimize
from coopslam.se2 import compose, relative


def _edges(a, b, z, info, robust=None) -> Edges:
    a = np.asarray(a, np.int64)
    return Edges(a, np.asarray(b, np.int64), np.asarray(z, float), np.asarray(info, float),
                 np.zeros(a.shape[0], bool) if robust is None else np.asarray(robust, bool))


def _square(n: int = 40) -> np.ndarray:
    """A closed path: 1 m steps, a quarter turn every 10 steps (the last pose is back at the first)."""
    p = np.zeros((n + 1, 3))
    for k in range(1, n + 1):
        p[k] = compose(p[k - 1], [1.0, 0.0, np.pi / 2 if k % 10 == 0 else 0.0])
    return p


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, 3))
    e = _edges([0, 2, 4, 1], [1, 3, 5, 5], rng.normal(size=(4, 3)), np.tile(np.eye(3), (4, 1, 1)))
    err, ja, jb = edge_errors(x, e)
    eps = 1e-7
    for k in range(len(e)):
        for j in range(3):
            for node, jac in ((e.a[k], ja), (e.b[k], jb)):
                xp = x.copy()
                xp[node, j] += eps
                num = (edge_errors(xp, e)[0][k] - err[k]) / eps
                np.testing.assert_allclose(num, jac[k][:, j], atol=1e-5)


def test_a_world_frame_information_weighs_the_same_perturbation_on_the_edge():
    """A matcher's J^T J is over the pose's world (x, y, theta); the edge's error is in the pose's own
    frame. Converted, e^T info e must be the world quadratic form for any heading (a corridor along
    world y holds world x; at heading 90 degrees that is the pose's own y)."""
    rng = np.random.default_rng(3)
    h_world = np.diag([400.0, 4.0, 900.0])  # holds world x and the heading, hardly world y
    h_world[0, 2] = h_world[2, 0] = 30.0
    for theta in (0.0, np.pi / 2, np.pi, -2.3, 0.7):
        a = np.array([1.0, -2.0, 0.4])
        b = np.array([3.0, 1.5, theta])
        z = relative(a, b)
        e = _edges([0], [1], z[None, :], information_in_pose_frame(h_world, theta)[None])
        for _ in range(5):
            delta = rng.normal(scale=1e-4, size=3)
            err = edge_errors(np.stack((a, b + delta)), e)[0][0]
            want = delta @ h_world @ delta
            assert abs(err @ e.info[0] @ err - want) < 1e-3 * want
    # and the plain matrix would weigh world y as world x at 90 degrees: the check above can fail
    wrong = edge_errors(np.stack((a, np.array([3.0, 1.5 + 1e-4, np.pi / 2]))),
                        _edges([0], [1], relative(a, np.array([3.0, 1.5, np.pi / 2]))[None, :], h_world[None]))[0][0]
    assert wrong @ h_world @ wrong > 50 * (1e-4**2 * h_world[1, 1])


def test_consistent_edges_are_a_solution():
    true = _square()
    n = true.shape[0]
    e = _edges(np.arange(n - 1), np.arange(1, n), relative(true[:-1], true[1:]), np.tile(np.eye(3) * 100, (n - 1, 1, 1)))
    sol = optimize(true, e)
    np.testing.assert_allclose(sol.poses, true, atol=1e-9)
    assert sol.cost_end < 1e-12


def test_a_loop_edge_takes_out_the_drift_and_node_0_stays():
    rng = np.random.default_rng(0)
    true = _square()
    n = true.shape[0]
    steps = relative(true[:-1], true[1:]) + rng.normal(0.0, [0.02, 0.02, 0.01], (n - 1, 3))
    info = np.tile(np.diag([1 / 0.02**2, 1 / 0.02**2, 1 / 0.01**2]), (n - 1, 1, 1))
    start = np.zeros((n, 3))
    for k in range(1, n):
        start[k] = compose(start[k - 1], steps[k - 1])
    loop = _edges(np.r_[np.arange(n - 1), 0], np.r_[np.arange(1, n), n - 1],
                  np.vstack((steps, relative(true[0], true[-1])[None])),
                  np.vstack((info, np.eye(3)[None] * 1e6)))
    sol = optimize(start, loop)
    before = np.hypot(*(start[:, :2] - true[:, :2]).T).max()
    after = np.hypot(*(sol.poses[:, :2] - true[:, :2]).T).max()
    assert before > 0.5  # the odometry chain alone ends far from where it began
    assert after < 0.4 * before
    np.testing.assert_allclose(sol.poses[0], start[0], atol=1e-9)
    assert np.hypot(*(sol.poses[-1, :2] - sol.poses[0, :2])) < 0.01  # the loop closes
    assert sol.cost_end < sol.cost_start


def _drifted_square(rng):
    """The square's true poses, and a chain of noisy steps that ends far from where it began."""
    true = _square()
    n = true.shape[0]
    steps = relative(true[:-1], true[1:]) + rng.normal(0.0, [0.02, 0.02, 0.01], (n - 1, 3))
    start = np.zeros((n, 3))
    for k in range(1, n):
        start[k] = compose(start[k - 1], steps[k - 1])
    info = np.tile(np.diag([1 / 0.02**2, 1 / 0.02**2, 1 / 0.01**2]), (n - 1, 1, 1))
    return true, steps, info, start


def test_robust_loops_close_from_far_and_a_wrong_one_is_dropped():
    """Graduated non-convexity: right loops whose error at the start is large still close (the first
    solution is convex), and a wrong loop among them ends with no weight."""
    rng = np.random.default_rng(0)
    true, steps, info, start = _drifted_square(rng)
    n = true.shape[0]
    right = [(0, n - 1), (1, n - 2), (2, n - 3)]  # the end seen from the start
    a = np.r_[np.arange(n - 1), [i for i, _ in right], 3]
    b = np.r_[np.arange(1, n), [j for _, j in right], n - 5]
    z = np.vstack((steps, [relative(true[i], true[j]) for i, j in right],
                   relative(true[3], true[n - 5]) + np.array([1.5, -1.0, 0.4])))  # the wrong one: 1.8 m, 23 deg off
    robust = np.r_[np.zeros(n - 1, bool), np.ones(len(right) + 1, bool)]
    e = _edges(a, b, z, np.vstack((info, np.tile(np.eye(3) * 1e4, (len(right) + 1, 1, 1)))), robust)
    sol = optimize(start, e)
    assert np.hypot(*(start[-1, :2] - true[-1, :2])) > 0.5  # far off at the start
    assert sol.inliers[robust].tolist() == [True, True, True, False]
    assert np.hypot(*(sol.poses[-1, :2] - sol.poses[0, :2])) < 0.02  # the loop closes
    plain = optimize(start, Edges(e.a, e.b, e.z, e.info, np.zeros(len(e), bool)))
    err = lambda p: np.hypot(*(p[:, :2] - true[:, :2]).T).max()  # noqa: E731
    assert err(sol.poses) < 0.5 * err(plain.poses)  # counted in full, the wrong loop bends the square


def test_no_edges_leaves_the_poses():
    x = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.3]])
    sol = optimize(x, _edges([], [], np.zeros((0, 3)), np.zeros((0, 3, 3))))
    np.testing.assert_array_equal(sol.poses, x)


def test_each_step_solves_the_normal_equations_as_a_dense_solve_does():
    # the first step finds the ordering, the later ones build the matrix in it: both must be exact
    rng = np.random.default_rng(1)
    true, steps, info, start = _drifted_square(rng)
    n = true.shape[0]
    e = _edges(np.r_[np.arange(n - 1), 0, 5], np.r_[np.arange(1, n), n - 1, 25],
               np.vstack((steps, relative(true[0], true[-1])[None], relative(true[5], true[25])[None])),
               np.vstack((info, np.eye(3)[None] * 1e4, np.eye(3)[None] * 1e4)))
    normal = _Normal(n, e)
    x = start.copy()
    weight = np.ones(len(e))
    for _ in range(3):
        err, ja, jb = edge_errors(x, e)
        h = np.diag(normal.diag)
        g = np.zeros(3 * n)
        for k in range(len(e)):
            idx = np.r_[3 * e.a[k] + np.arange(3), 3 * e.b[k] + np.arange(3)]
            jac = np.hstack((ja[k], jb[k]))
            h[np.ix_(idx, idx)] += jac.T @ e.info[k] @ jac
            g[idx] += jac.T @ e.info[k] @ err[k]
        dx = normal.step(x, weight)
        np.testing.assert_allclose(dx.ravel(), np.linalg.solve(h, -g), rtol=1e-8, atol=1e-10)
        x = x + dx


def test_normal_equations_kernel_matches_twin():
    """The numba kernel that sums each edge's J^T W J and J^T W e agrees with its NumPy twin, and with
    the Jacobians of edge_errors."""
    from coopslam.kernels.posegraph import normal_equations
    from coopslam.kernels.reference import normal_equations_dense

    rng = np.random.default_rng(5)
    n, m = 7, 12
    x = rng.normal(size=(n, 3)) * [3.0, 3.0, 2.0]
    a = rng.integers(0, n, m)
    b = (a + rng.integers(1, n, m)) % n
    info = np.array([q @ q.T + np.eye(3) for q in rng.normal(size=(m, 3, 3))])
    e = _edges(a, b, rng.normal(size=(m, 3)), info)
    weight = rng.uniform(0.0, 1.0, m)
    normal = _Normal(n, e)
    k = 36 * m
    got = normal_equations(x, e.a, e.b, e.z, e.info, weight, normal.slot[:k], len(normal.indices))
    want = normal_equations_dense(x, e.a, e.b, e.z, e.info, weight, normal.slot[:k], len(normal.indices))
    np.testing.assert_allclose(got[0], want[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-12, atol=1e-12)
    # the same Jacobians as edge_errors gives
    err, ja, jb = edge_errors(x, e)
    g = np.zeros(3 * n)
    for j in range(m):
        jac = np.hstack((ja[j], jb[j]))
        g[np.r_[3 * a[j] + np.arange(3), 3 * b[j] + np.arange(3)]] += weight[j] * jac.T @ info[j] @ err[j]
    np.testing.assert_allclose(got[1], g, rtol=1e-12, atol=1e-12)
