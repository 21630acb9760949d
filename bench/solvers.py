"""Pose-graph solvers on the back end's own graphs: ours against scipy's and gtsam's.

For each Freiburg log the improved preset's filter maps it (keep_scans), and the back end
(:class:`coopslam.posegraph.backend.Backend`) is fed its scans with the filter's final trajectory up to each,
which gives the graph the back end solves at the end: the filter's steps and every confirmed loop. That
graph is then solved, from the filter's trajectory, by

- ours: sparse Gauss-Newton with graduated non-convexity on the loops (:func:`coopslam.posegraph.graph.optimize`);
- scipy: ``scipy.optimize.least_squares`` (trust region, sparse Jacobian) with a Cauchy loss on the loops;
- gtsam (when ``import gtsam`` works; ``pip install gtsam``): Levenberg-Marquardt with a Cauchy m-estimator on
  the loops, and gtsam's GNC optimizer with truncated least squares;

each once as found, and once with wrong loops added (``--wrong`` of them, each a random loop between two
nodes 20 or more apart, a few metres off). Per solver: wall time, the relations error of the solution's
processed scans (each input scan placed from them as the run does), and how far its poses lie from ours.

    python bench/solvers.py                     # aces, mit-csail, seed 1 (a few minutes on 2 cores)
    python bench/solvers.py --datasets aces --wrong 20

The table goes into docs/RESULTS.md between ``<!-- bench:solvers -->`` markers and is printed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import DATA, stamp, write_section  # noqa: E402


def graph(log: Path, seed: int):
    """The back end's final graph of one run: (edges, the filter's processed poses, the run's scan poses)."""
    from coopslam import Mapper, pipeline, preset
    from coopslam.datasets.base import open_dataset
    from coopslam.posegraph.backend import Backend

    cfg = preset("improved").updated({"backend": {"enabled": False}, "filter": {"seed": seed}})
    ds = open_dataset(log, pipeline.dataset_options(cfg))
    mapper = Mapper(cfg, name=str(log), keep_scans=True)
    for scan in ds:
        mapper.add_scan(scan)
    scan_poses = mapper._scans  # every input scan's pose is placed from the processed ones, as the run does
    result = mapper.finish(ds.stats)
    chain = result.processed.poses
    backend = Backend(preset("improved").updated({"filter": {"seed": seed}}))
    for k, scan in enumerate(result.scans):
        backend.add_node(scan, chain[: k + 1])
    backend._set_chain(chain)
    return backend._edges(), chain, scan_poses, cfg


def with_wrong_loops(edges, chain, n_wrong: int, rng):
    from coopslam.posegraph.graph import Edges
    from coopslam.se2 import compose, relative

    n = len(chain)
    a = rng.integers(0, n - 21, n_wrong)
    b = a + rng.integers(20, np.maximum(21, n - a))
    b = np.minimum(b, n - 1)
    off = np.column_stack((rng.uniform(-3, 3, n_wrong), rng.uniform(-3, 3, n_wrong), rng.uniform(-0.5, 0.5, n_wrong)))
    z = compose(relative(chain[a], chain[b]), off)
    info = np.tile(np.diag([2500.0, 2500.0, 2500.0]), (n_wrong, 1, 1))
    return Edges.concat([edges, Edges(a, b, z, info, np.ones(n_wrong, bool))])


def solve_ours(x0, edges):
    from coopslam.posegraph.graph import optimize

    return optimize(x0, edges, iterations=15).poses


def _whitened(edges):
    """Per edge the square root of its information (E, 3, 3), so that r = L e is unit-variance."""
    vals, vecs = np.linalg.eigh(edges.info)
    return np.einsum("eij,ej,ekj->eik", vecs, np.sqrt(np.maximum(vals, 0.0)), vecs)


def solve_scipy(x0, edges):
    import scipy.sparse as sp
    from scipy.optimize import least_squares

    from coopslam.posegraph.graph import edge_errors

    n = len(x0)
    root = _whitened(edges)
    loop = edges.robust

    def residuals(v):
        x = np.vstack((x0[:1], v.reshape(n - 1, 3)))
        e, _, _ = edge_errors(x, edges)
        r = np.einsum("eij,ej->ei", root, e)
        return r.ravel()

    # the Jacobian's pattern: each edge's three residuals depend on its two poses (node 0 is held)
    cols = np.hstack((3 * (edges.a[:, None] - 1) + np.arange(3), 3 * (edges.b[:, None] - 1) + np.arange(3)))  # (E, 6)
    rr = np.repeat(3 * np.arange(len(edges))[:, None] + np.arange(3), 6, axis=1).reshape(len(edges), 3, 6)
    cc = np.broadcast_to(cols[:, None, :], rr.shape)
    ok = cc >= 0
    sparsity = sp.coo_matrix((np.ones(int(ok.sum())), (rr[ok], cc[ok])), shape=(3 * len(edges), 3 * (n - 1)))
    # Cauchy on the loops only: scale the loop residuals by hand (least_squares has one loss for all)
    first = least_squares(residuals, x0[1:].ravel(), jac_sparsity=sparsity, method="trf", x_scale="jac", max_nfev=50)
    v = first.x

    def robust_residuals(v):
        r = residuals(v).reshape(-1, 3)
        s = np.sqrt(np.sum(r[loop] ** 2, axis=1))
        c = 3.0  # Cauchy scale, in units of chi
        r[loop] *= (np.sqrt(c * c * np.log1p((s / c) ** 2)) / np.maximum(s, 1e-12))[:, None]
        return r.ravel()

    second = least_squares(robust_residuals, v, jac_sparsity=sparsity, method="trf", x_scale="jac", max_nfev=50)
    return np.vstack((x0[:1], second.x.reshape(n - 1, 3)))


def solve_gtsam(x0, edges, gnc: bool):
    import gtsam

    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*x0[0]), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)))
    for a, b, z, info, robust in zip(edges.a, edges.b, edges.z, edges.info, edges.robust):
        model = gtsam.noiseModel.Gaussian.Information(info + 1e-9 * np.eye(3))
        if robust and not gnc:
            model = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(3.0), model)
        g.add(gtsam.BetweenFactorPose2(int(a), int(b), gtsam.Pose2(*z), model))
    init = gtsam.Values()
    for k, p in enumerate(x0):
        init.insert(k, gtsam.Pose2(*p))
    if gnc:
        params = gtsam.GncLMParams()
        params.setLossType(gtsam.GncLossType.TLS)
        known = [i + 1 for i, r in enumerate(edges.robust) if not r]  # factor 0 is the prior
        params.setKnownInliers([0, *known])
        result = gtsam.GncLMOptimizer(g, init, params).optimize()
    else:
        result = gtsam.LevenbergMarquardtOptimizer(g, init).optimize()
    return np.array([[result.atPose2(k).x(), result.atPose2(k).y(), result.atPose2(k).theta()] for k in range(len(x0))])


def relations_error(poses, chain_scan_poses, cfg, name: str) -> float:
    from coopslam.evaluation.relations import evaluate_relations, read_relations
    from coopslam.types import Trajectory

    sp = chain_scan_poses
    own = np.unique([o for o in sp.owner if o >= 0])
    pose_of = {int(k): p for k, p in zip(own, poses)}
    traj = Trajectory(np.asarray(sp.stamps), sp.poses(pose_of, int(own[0]), cfg.filter.fill_smoothing))
    return float(evaluate_relations(traj, read_relations(DATA / f"{name}.relations")).trans_mean)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", nargs="+", default=["aces", "mit-csail"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--wrong", type=int, default=10, help="wrong loops added in the second solve (default 10)")
    args = ap.parse_args()
    try:
        import gtsam  # noqa: F401

        have_gtsam = True
    except ImportError:
        have_gtsam = False
    solvers = {"ours (Gauss-Newton, GNC truncated least squares)": solve_ours,
               "scipy least_squares (trf, Cauchy on loops)": solve_scipy}
    if have_gtsam:
        solvers["gtsam Levenberg-Marquardt (Cauchy on loops)"] = lambda x, e: solve_gtsam(x, e, gnc=False)
        solvers["gtsam GNC (truncated least squares)"] = lambda x, e: solve_gtsam(x, e, gnc=True)
    rows = ["| log | graph | solver | wall (s) | relations error (m) | max distance from ours (m) |",
            "| --- | --- | --- | --- | --- | --- |"]
    rng = np.random.default_rng(0)
    for name in args.datasets:
        edges, chain, scan_poses, cfg = graph(DATA / f"{name}.clf.gz", args.seed)
        filt = relations_error(chain, scan_poses, cfg, name)
        rows.append(f"| {name} | the filter's trajectory | - | - | {filt:.4f} | - |")
        for label, e in ((f"{len(chain)} nodes, {int(edges.robust.sum())} loops", edges),
                         (f"+ {args.wrong} wrong loops", with_wrong_loops(edges, chain, args.wrong, rng))):
            ours = None
            for solver, fn in solvers.items():
                t0 = time.perf_counter()
                poses = fn(chain, e)
                wall = time.perf_counter() - t0
                ours = poses if ours is None else ours
                far = float(np.hypot(*(poses[:, :2] - ours[:, :2]).T).max())
                rows.append(f"| {name} | {label} | {solver} | {wall:.2f} | {relations_error(poses, scan_poses, cfg, name):.4f} "
                            f"| {far:.3f} |")
                print(rows[-1], flush=True)
    note = "" if have_gtsam else "gtsam was not importable: its rows are missing (`pip install gtsam`).\n"
    text = "\n".join(rows) + "\n\n" + note + stamp(f"python bench/solvers.py --datasets {' '.join(args.datasets)} "
                                                   f"--seed {args.seed} --wrong {args.wrong}")
    write_section("solvers", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
