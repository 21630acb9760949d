"""The 3D path against the 2D one: the same simulated hen house and run (same seed: same route, movers
and odometry), logged once as 2D scans (CARMEN) and once as Mid-360 clouds (ROS 2 bag), both mapped
with the improved preset at the hen-house recipe's export settings (the written map at 2.5 cm cells,
``--export-l-free -0.6``, as ``coopslam demo``) and measured as written (the trinary map.pgm that
``coopslam eval henhouse`` reads) with ``evaluate_henhouse``. No ``--no-return-free``: an empty bin of
a projected cloud is a gap of the scan pattern as often as open space, and clearing along it would
erase walls.

    python bench/henhouse3d.py                       # small house, 10 Hz as the Mid-360 (about 2000 frames), 20k points/frame
    python bench/henhouse3d.py --rate 2              # the same at 2 Hz: a quick check (about 400 frames)
    python bench/henhouse3d.py --size paper --rate 2 # the paper's house (long)

Rows: the 2D log; the 3D bag read with de-skew (per-point times and odometry, ``coopslam map --deskew``)
and without; and the 3D bag with de-skew and other projection windows (a bin's range is the mean of the
returns within the window of its nearest one, 12 cm by default; window 0 is the nearest return alone,
which is biased short by about σ·E[min of k normals] for k noisy returns of one surface).
The table goes into docs/RESULTS.md between ``<!-- bench:henhouse3d -->`` markers and is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np


ROOT = Path(__file__).resolve().parents[1]
QUANTITIES = ("house_length", "aisle_width", "row_length")
sys.path.insert(0, str(ROOT / "bench"))
from run import publish  # noqa: E402  (the shared RESULTS.md section writer)


@contextmanager
def projection_window(window: float | None):
    """Map with the cloud projection's ``cluster`` window set to ``window`` (None: the default)."""
    import dataclasses

    import coopslam.datasets.rosbag.dataset as rosbag
    from coopslam.datasets.cloud import CloudProjection

    if window is None:
        yield
        return
    saved = rosbag.project_cloud

    def project(points, times=None, extrinsic=None, projection=None, **kw):
        proj = dataclasses.replace(projection or CloudProjection(), cluster=window)
        return saved(points, times, extrinsic, proj, **kw)

    rosbag.project_cloud = project
    try:
        yield
    finally:
        rosbag.project_cloud = saved


def measure(log: Path, truth: Path, gt: Path, cfg, deskew: bool | None, window: float | None = None) -> dict:
    from coopslam import pipeline
    from coopslam.evaluation.henhouse import evaluate_henhouse
    from coopslam.evaluation.truth import read_truth
    from coopslam.io.tum import read_tum

    from coopslam.io.map_server import read_map, write_map

    t0 = time.perf_counter()
    options = None if deskew is None else pipeline.dataset_options(cfg, deskew=deskew)
    with projection_window(window):
        res = pipeline.run(log, None, cfg, options=options)
    with tempfile.TemporaryDirectory(prefix="bench-henhouse3d-map-") as tmp:  # measured as written
        write_map(Path(tmp) / "map", res.map, cfg.map.export_occupied, cfg.map.export_free)
        written = read_map(Path(tmp) / "map.yaml")
    ev = evaluate_henhouse(read_truth(truth), written, res.trajectory, read_tum(gt))
    out = {"wall": time.perf_counter() - t0, "ate": ev.ate.rmse if ev.ate else float("nan")}
    for q in ev.quantities:
        out[q.name] = (q.rmse, q.max_abs_error, q.n_measured, len(q.lines))
    return out


def combine(results: list[dict]) -> dict:
    """One row from the runs of several filter seeds: per length the median RMSE, with every run's RMSE
    (one run: its max error instead); the median ATE and map time."""
    out = {"wall": float(np.median([r["wall"] for r in results])),
           "ate": float(np.median([r["ate"] for r in results]))}
    for q in QUANTITIES:
        rmse = [r[q][0] for r in results]
        k = min(r[q][2] for r in results)
        n = results[0][q][3]
        detail = results[0][q][1] if len(results) == 1 else rmse
        out[q] = (float(np.median(rmse)), detail, k, n)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["tiny", "small", "paper"], default="small")
    ap.add_argument("--rate", type=float, default=10.0,
                    help="scans / frames per second, both runs (default 10, the Mid-360's; 2 for a quick check)")
    ap.add_argument("--points", type=int, default=20000, help="points per 3D frame (default 20000)")
    ap.add_argument("--particles", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0, help="simulation seed (default 0)")
    ap.add_argument("--filter-seeds", type=int, nargs="+", default=None, metavar="S",
                    help="map each input with these filter seeds and report medians (default: the simulation seed)")
    ap.add_argument("--export-resolution", type=float, default=None,
                    help="cell size of the measured map, m (default: the hen-house setting, sim.params.MAP_RESOLUTION)")
    ap.add_argument("--no-write", action="store_true", help="print only, leave docs/RESULTS.md alone")
    args = ap.parse_args(argv)

    from coopslam.config import preset
    from coopslam.sim.bag3d import simulate_henhouse_3d
    from coopslam.sim.mid360 import Mid360Params
    from coopslam.sim.params import MAP_FREE_LOGODDS, MAP_RESOLUTION, SimulationParams
    from coopslam.sim.run import simulate_henhouse

    base = SimulationParams.preset(args.size).model_dump()
    base["sensor"]["rate_hz"] = args.rate
    params = SimulationParams.model_validate(base)
    export = MAP_RESOLUTION if args.export_resolution is None else args.export_resolution
    seeds = args.filter_seeds or [args.seed]
    cfgs = [preset("improved").updated({"filter": {"particles": args.particles, "seed": s},
                                        "map": {"export_resolution": export, "export_l_free": MAP_FREE_LOGODDS}})
            for s in seeds]
    with tempfile.TemporaryDirectory(prefix="bench-henhouse3d-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        r2 = simulate_henhouse(params, tmp / "2d", args.seed)
        t1 = time.perf_counter()
        r3 = simulate_henhouse_3d(params, tmp / "3d", args.seed, lidar=Mid360Params(points_per_frame=args.points))
        t2 = time.perf_counter()
        runs = [
            ("2D log (CARMEN)", lambda c: measure(r2.log, r2.truth, r2.groundtruth, c, None)),
            ("3D bag, --deskew", lambda c: measure(r3.bag, r3.truth, r3.groundtruth, c, True)),
            ("3D bag, no de-skew", lambda c: measure(r3.bag, r3.truth, r3.groundtruth, c, False)),
            ("3D bag, --deskew, nearest return per bin (window 0)",
             lambda c: measure(r3.bag, r3.truth, r3.groundtruth, c, True, 0.0)),
            ("3D bag, --deskew, window 8 cm", lambda c: measure(r3.bag, r3.truth, r3.groundtruth, c, True, 0.08)),
        ]
        rows = [(name, combine([run(c) for c in cfgs])) for name, run in runs]
    ref = rows[0][1]
    lines = [
        f"House `{args.size}`, seed {args.seed}, {r2.n_scans} scans / {r3.n_frames} frames at {args.rate:g} Hz, "
        f"{r3.n_points / r3.n_frames:.0f} points per 3D frame (of {args.points}), improved preset, "
        f"{args.particles} particles, the written map (map.pgm) measured at {export:g} m cells, export_l_free "
        f"{MAP_FREE_LOGODDS:g}. Simulation: 2D {t1 - t0:.1f} s, 3D {t2 - t1:.1f} s "
        f"({(t2 - t1) / r3.n_frames * 1e3:.0f} ms per frame incl. writing).",
        "",
        ("RMSE (max |error|) of each length over its measuring lines, cm" if len(seeds) == 1 else
         f"Median over filter seeds {', '.join(map(str, seeds))} of each length's RMSE over its measuring lines, cm "
         "(each seed's RMSE in brackets); ATE and map time: medians") +
        "; ratio = RMSE / RMSE of the 2D log (within 20%: ratio ≤ 1.20).",
        "",
        "| input | house length | ratio | aisle width | ratio | row length | ratio | ATE RMSE (cm) | map (s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in rows:
        cells = []
        for q in QUANTITIES:
            rmse, detail, k, n = r[q]
            detail = ", ".join(f"{v * 100:.1f}" for v in np.atleast_1d(detail))
            cells.append(f"{rmse * 100:.1f} ({detail})" + ("" if k == n else f" {k}/{n} lines"))
            ratio = rmse / ref[q][0] if ref[q][0] > 0 else float("nan")
            cells.append("–" if r is ref else f"{ratio:.2f}" + (" ✓" if ratio <= 1.2 else " ✗"))
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {r['ate'] * 100:.1f} | {r['wall']:.1f} |")
    cmd = "python bench/henhouse3d.py" + (" " + " ".join(argv if argv is not None else sys.argv[1:])).rstrip()
    lines += ["", f"Measured {time.strftime('%Y-%m-%d')} with `{cmd.strip()}` on {os.cpu_count()} cores."]
    text = "\n".join(lines)
    publish("henhouse3d", "## 3D hen house (Mid-360 bag) against 2D\n\n" + text, no_write=args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
