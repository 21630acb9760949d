"""The back end's edges against the truth: how far off each kind of edge is, and what it claims.

For each simulated world (the paper hen house, with ``--second`` the bench's second house, with
``--building`` the office floor of ``coopslam simulate building``), the improved preset's filter maps the
log (``keep_scans``: the processed scans and the filter's poses), and the back end
(:class:`coopslam.posegraph.backend.Backend`) is fed those scans with the filter's final trajectory up to
each. Each edge of its final graph (the filter's steps, and the loop matches the solution kept) is then
taken at the true poses of its two scans (:func:`coopslam.posegraph.graph.edge_errors`), in the edge's own
frame: along, across and heading; and the filter's steps chained over 10 and 50 steps, which is what a
loop between two scans that far apart is weighed against. The table gives per kind the error's standard deviation and mean, what
the edges claim (the median of the square roots of their covariance's diagonal, over the directions they
hold), and the error whitened by the edge's information (1 where an edge claims what it has, below 1
where it claims too little).

    python bench/graph_edges.py                       # paper house, seeds 0-2 (minutes on 2 cores)
    python bench/graph_edges.py --seeds 0 --second --building

This is how ``backend.step_sigma`` was set (docs/RESULTS.md, "Loop closure"). The table goes into
docs/RESULTS.md between ``<!-- bench:graph-edges -->`` markers and is printed.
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
from run import stamp, publish  # noqa: E402  (the shared RESULTS.md section writer)

SPANS = (10, 50)  # the filter's steps, also chained over these many
WRONG_M = 0.2  # an edge this far off the truth is wrong (a loop one aisle over is 2 m off)


def edge_table(result, truth_traj, config) -> dict[str, dict]:
    """Per kind of edge: count, error sd and mean (along, across m; heading rad), claimed sd, whitened sd."""
    from coopslam.evaluation.relations import nearest_index
    from coopslam.posegraph.backend import Backend
    from coopslam.posegraph.graph import Edges, edge_errors
    from coopslam.se2 import relative

    chain = result.processed.poses
    backend = Backend(config)
    for k, scan in enumerate(result.scans):
        backend.add_node(scan, chain[: k + 1])
    kept = backend.finish(chain).loops
    idx, dt = nearest_index(truth_traj.stamps, result.processed.stamps)
    if dt.max() > 1e-6:
        raise SystemExit(f"a processed scan has no ground-truth pose at its stamp ({dt.max():.3f} s off)")
    true = truth_traj.poses[idx]
    step_info = np.diag(1.0 / np.asarray(config.backend.step_sigma) ** 2)
    n = len(chain)
    steps = Edges(np.arange(n - 1), np.arange(1, n), relative(chain[:-1], chain[1:]),
                  np.repeat(step_info[None], n - 1, 0), np.zeros(n - 1, bool))
    kinds = {"step": steps}
    # the filter's steps chained over a span: what a loop between two scans that far apart is weighed
    # against. Claimed: the chain of that many steps (heading exactly; along and across at least that,
    # the chain's heading error adds to them)
    for span in SPANS:
        if n > span:
            kinds[f"{span} steps"] = Edges(np.arange(n - span), np.arange(span, n), relative(chain[:-span], chain[span:]),
                                           np.repeat(step_info[None] / span, n - span, 0), np.zeros(n - span, bool))
    if kept:
        kinds["loop"] = Edges(np.array([lp.a for lp in kept]), np.array([lp.b for lp in kept]),
                              np.array([lp.z for lp in kept]), np.array([lp.info for lp in kept]),
                              np.ones(len(kept), bool))
    out = {}
    for name, edges in kinds.items():
        e, _, _ = edge_errors(true, edges)
        info = edges.info
        held = np.array([np.diag(i) > 1e-9 for i in info])
        claimed = np.sqrt(np.array([np.diag(np.linalg.pinv(i)) for i in info]))
        claimed = np.array([np.median(claimed[held[:, j], j]) if held[:, j].any() else np.nan for j in range(3)])
        vals, vecs = np.linalg.eigh(info)
        white = np.einsum("nji,nj->ni", vecs * np.sqrt(np.maximum(vals, 0.0))[:, None, :], e)
        out[name] = {"n": len(edges), "sd": e.std(axis=0), "mean": e.mean(axis=0), "claimed": claimed,
                     "white": white.std(axis=0), "wrong": int((np.hypot(e[:, 0], e[:, 1]) > WRONG_M).sum())}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="house seeds (default 0 1 2)")
    ap.add_argument("--second", action="store_true", help="also the second house (first seed)")
    ap.add_argument("--building", action="store_true", help="also the office floor (first seed)")
    ap.add_argument("--size", choices=["paper", "small", "tiny"], default="paper",
                    help="the simulator's house (default paper; tiny: a quick check of this script)")
    ap.add_argument("--no-write", action="store_true", help="print only, leave docs/RESULTS.md alone")
    args = ap.parse_args(argv)

    from coopslam import pipeline
    from coopslam.config import preset
    from coopslam.io.tum import read_tum
    from coopslam.sim.params import NO_RETURN_FREE

    config = preset("improved").updated({"input": {"no_return_free": NO_RETURN_FREE}})
    filter_only = config.updated({"backend": {"enabled": False}})
    worlds = [(f"{args.size} house", s, ["henhouse", "--size", args.size], "henhouse.clf") for s in args.seeds]
    if args.second:
        worlds.append(("second house", args.seeds[0], ["henhouse", *SECOND], "henhouse.clf"))
    if args.building:
        worlds.append(("office floor", args.seeds[0], ["building"], "building.clf"))

    def cells(v):
        return f"{100 * v[0]:.2f}, {100 * v[1]:.2f}, {np.degrees(v[2]):.3f}"
    rows = ["| world | seed | edges | n | over 20 cm off | error sd: along, across (cm), heading (°) | claimed sd "
            "| mean error | whitened sd |",
            "|---|---|---|---|---|---|---|---|---|"]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-graph-edges-") as tmp:
        for h, (title, seed, world, name) in enumerate(worlds):
            sim = Path(tmp) / f"sim-{h}"
            cli("simulate", world[0], "--out", str(sim), "--seed", str(seed), "--quiet", *world[1:])
            log = sim / name
            result = pipeline.build_map(pipeline.open_dataset(log, pipeline.dataset_options(filter_only)),
                                        filter_only, keep_scans=True)
            first = len(rows)
            for kind, r in edge_table(result, read_tum(sim / "groundtruth.tum"), config).items():
                rows.append(f"| {title} | {seed} | {kind} | {r['n']} | {r['wrong']} | {cells(r['sd'])} | {cells(r['claimed'])} | "
                            f"{cells(r['mean'])} | {r['white'][0]:.2f}, {r['white'][1]:.2f}, {r['white'][2]:.2f} |")
            print("\n".join(rows[first:]), flush=True)
    b = config.backend
    text = ("\n".join(rows) + "\n\n"
            f"The improved preset's back end (step_sigma {list(b.step_sigma)}, loop_sigma {b.loop_sigma}, "
            f"match_sigma {b.match_sigma}), its edges at the filter's poses (the loops its final solution kept), "
            "their errors at the true poses in each edge's frame. Claimed sd: the median over the edges of the "
            "square roots of their covariance's diagonal, over the edges that hold that direction. Whitened sd: of "
            "the error times the square root of the edge's information, 1 where an edge claims what it has. "
            "Over 20 cm off: edges whose error at the true poses is larger (a loop one aisle over is 2 m off; "
            "the chained steps, how far the filter drifts over that span). "
            f"Total {time.perf_counter() - t0:.0f} s.\n"
            + stamp(" ".join(["python bench/graph_edges.py", *(argv if argv is not None else sys.argv[1:])])))
    publish("graph-edges", "### The back end's edges against the truth\n\n" + text, no_write=args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
