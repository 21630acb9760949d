"""The smoother's constraints against the truth: how far off each kind of edge is, and what it claims.

For each simulated hen house (the paper's, and with ``--second`` the bench's second house), the improved
preset maps the log without its smoother (``keep_scans``: the processed scans and the filter's poses),
and :func:`coopslam.posegraph.smoother.constraints` builds the graph the smoother would solve. Each edge's
error is then taken at the true poses of its two scans (:func:`coopslam.posegraph.graph.edge_errors`), in
the edge's own frame: along, across and heading. The table gives, per kind of edge (the filter's steps,
the matches against the previous submap, the far matches), the error's standard deviation, what the edges
claim (the median of the square roots of their covariance's diagonal), and the error whitened by the
edge's information (1 where the edge claims what it has, below 1 where it claims too little).

    python bench/smoother_edges.py                    # paper house, seeds 0-2 (about 4 minutes on 2 cores)
    python bench/smoother_edges.py --seeds 0 --second # and the second house

This is how ``smoother.step_sigma`` was set (docs/RESULTS.md, the smoother's edges). The table goes into
docs/RESULTS.md between ``<!-- bench:smoother-edges -->`` markers and is printed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from henhouse import SECOND, cli  # noqa: E402  (the second house, and the CLI runner, of the hen-house bench)
from run import stamp, write_section  # noqa: E402  (the shared RESULTS.md section writer)


def edge_table(result, truth_traj, config) -> dict[str, dict]:
    """Per kind of edge: count, error sd (along, across m; heading rad), claimed sd, whitened sd."""
    from coopslam.evaluation.relations import nearest_index
    from coopslam.posegraph.graph import edge_errors
    from coopslam.posegraph.smoother import KINDS, constraints

    c = constraints(result.scans, result.processed.poses, config)
    idx, dt = nearest_index(truth_traj.stamps, result.processed.stamps)
    if dt.max() > 1e-6:
        raise SystemExit(f"a processed scan has no ground-truth pose at its stamp ({dt.max():.3f} s off)")
    true = truth_traj.poses[idx]
    err, _, _ = edge_errors(true, c.edges)
    out = {}
    for kind, name in enumerate(KINDS):
        sel = c.kind == kind
        if not sel.any():
            continue
        e, info = err[sel], c.edges.info[sel]
        claimed = np.sqrt(np.array([np.diag(np.linalg.pinv(i)) for i in info]))
        chol = np.linalg.cholesky(info + 1e-12 * np.eye(3))
        white = np.einsum("nji,nj->ni", chol, e)  # L^T e: unit variance where the information is right
        out[name] = {"n": int(sel.sum()), "sd": e.std(axis=0), "mean": e.mean(axis=0),
                     "claimed": np.median(claimed, axis=0), "white": white.std(axis=0)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="house seeds (default 0 1 2)")
    ap.add_argument("--second", action="store_true", help="also the second house (first seed)")
    ap.add_argument("--size", choices=["paper", "small", "tiny"], default="paper",
                    help="the simulator's house (default paper; tiny: a quick check of this script)")
    ap.add_argument("--no-write", action="store_true", help="print only, leave docs/RESULTS.md alone")
    args = ap.parse_args(argv)

    from coopslam import pipeline
    from coopslam.config import preset
    from coopslam.io.tum import read_tum
    from coopslam.sim.params import NO_RETURN_FREE

    # the filter's input as bench/henhouse.py maps it (its export settings draw only the written map)
    config = preset("improved").updated({"input": {"no_return_free": NO_RETURN_FREE}})
    filter_only = config.updated({"smoother": {"enabled": False}})
    houses = [(f"{args.size} house", s, ["--size", args.size]) for s in args.seeds]
    if args.second:
        houses.append(("second house", args.seeds[0], SECOND))

    def cells(v):
        return f"{100 * v[0]:.2f}, {100 * v[1]:.2f}, {np.degrees(v[2]):.3f}"
    rows = ["| house | seed | edges | n | error sd: along, across (cm), heading (°) | claimed sd | mean error "
            "| whitened sd |",
            "|---|---|---|---|---|---|---|---|"]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-smoother-edges-") as tmp:
        for h, (title, seed, extra) in enumerate(houses):
            sim = Path(tmp) / f"sim-{h}"  # simulated as bench/henhouse.py simulates it
            cli("simulate", "henhouse", "--out", str(sim), "--seed", str(seed), "--quiet", *extra)
            log = sim / "henhouse.clf"
            result = pipeline.build_map(pipeline.open_dataset(log, pipeline.dataset_options(filter_only)),
                                        filter_only, keep_scans=True)
            first = len(rows)
            for name, r in edge_table(result, read_tum(sim / "groundtruth.tum"), config).items():
                rows.append(f"| {title} | {seed} | {name} | {r['n']} | {cells(r['sd'])} | {cells(r['claimed'])} | "
                            f"{cells(r['mean'])} | {r['white'][0]:.2f}, {r['white'][1]:.2f}, {r['white'][2]:.2f} |")
            print("\n".join(rows[first:]), flush=True)
    s = config.smoother
    text = ("\n".join(rows) + "\n\n"
            f"The improved preset's smoother (step_sigma {list(s.step_sigma)}, match_sigma {s.match_sigma}, "
            f"prior_sigma {list(s.prior_sigma) if s.prior_sigma else None}), its edges at the filter's poses, their "
            "errors at the true poses in each edge's frame. Claimed sd: the median over the edges of the square "
            "roots of their covariance's diagonal. Whitened sd: of the error times the Cholesky factor of the "
            f"edge's information, 1 where an edge claims what it has. Total {time.perf_counter() - t0:.0f} s.\n"
            + stamp(" ".join(["python bench/smoother_edges.py", *(argv if argv is not None else sys.argv[1:])])))
    if args.no_write:
        print(text)
    else:  # write_section prints it too
        write_section("smoother-edges", "## The smoother's edges against the truth\n\n" + text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
