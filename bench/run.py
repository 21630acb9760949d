"""Benchmarks of coopslam on the Freiburg logs: accuracy, speed, memory, cost growth, determinism.

    python bench/run.py                     # everything (about 30-40 min on 2 cores)
    python bench/run.py accuracy            # one section: accuracy | cost | memory | determinism | inputs | odometry
    python bench/run.py accuracy --datasets intel --seeds 0 1 2
    python bench/run.py inputs --seeds 0 1 2 3 4 5 6 7 8 9 --jobs 2   # two runs at a time

With ``--jobs`` above 1 (accuracy and inputs) that many runs go at once: faster through many seeds, but
each run's wall time is then measured beside the others (the tables say so).

Every run is a separate ``coopslam map`` process (so peak RSS is that run's own), reading
``freiburg/`` of the benchmark data (``$COOPSLAM_DATA``, else ``shared/data`` in the nearest folder
above the repository: :func:`data_dir`); the tables go into docs/RESULTS.md between ``<!-- bench:NAME -->`` markers
and are printed. Numbers are medians over seeds where several seeds are given.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """The benchmark data: ``$COOPSLAM_DATA``, else ``shared/data`` in the nearest folder above the
    repository (beside a clone, or beside a folder of worktrees)."""
    if os.environ.get("COOPSLAM_DATA"):
        return Path(os.environ["COOPSLAM_DATA"]).expanduser()
    return next((p / "shared" / "data" for p in ROOT.parents if (p / "shared" / "data").is_dir()),
                ROOT.parent / "shared" / "data")


DATA = data_dir() / "freiburg"
RESULTS = ROOT / "docs" / "RESULTS.md"
PY = sys.executable

from coopslam.sim.params import NO_RETURN_FREE  # noqa: E402


def coopslam(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "coopslam", *args], capture_output=True, text=True, cwd=ROOT)


def map_run(log: Path, out: Path, *opts: str) -> dict:
    """One mapping run; returns its report plus the relations result when a relations file exists."""
    p = coopslam("map", str(log), "--out", str(out), "--quiet", *opts)
    if p.returncode != 0:
        raise RuntimeError(f"coopslam map {log.name} {' '.join(opts)} failed: {p.stderr.strip()}")
    report = json.loads((out / "report.json").read_text())
    rel = log.parent / (log.name.split(".")[0] + ".relations")
    if rel.exists():
        e = coopslam("eval", "relations", str(out / "trajectory.tum"), str(rel), "--json")
        report["relations"] = json.loads(e.stdout)
    return report


def pmap(fn, items, jobs: int) -> list:
    """``[fn(x) for x in items]``, ``jobs`` at a time (each call runs a coopslam process)."""
    if jobs <= 1:
        return [fn(x) for x in items]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(fn, items))


def jobs_flag(args) -> str:
    """The ``--jobs`` option as a table's command line shows it ('' for one at a time)."""
    return f" --jobs {args.jobs}" if args.jobs > 1 else ""


def jobs_note(args) -> str:
    return f"Runs went {args.jobs} at a time: wall times are each run's beside the others'.\n" if args.jobs > 1 else ""


def median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else float("nan")


def write_section(name: str, text: str) -> None:
    """Replace the text between <!-- bench:name --> and <!-- /bench:name --> in docs/RESULTS.md."""
    RESULTS.parent.mkdir(exist_ok=True)
    doc = RESULTS.read_text() if RESULTS.exists() else "# Results\n"
    start, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"
    block = f"{start}\n{text.rstrip()}\n{end}"
    if start in doc and end in doc:
        doc = doc[: doc.index(start)] + block + doc[doc.index(end) + len(end):]
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    RESULTS.write_text(doc)
    print(text)


def stamp(cmd: str) -> str:
    return f"\nMeasured {time.strftime('%Y-%m-%d')} with `{cmd}` on {os.cpu_count()} cores.\n"


# the rows of the accuracy table: name -> `coopslam map` options
VARIANTS = {"gmapping": ["--preset", "gmapping"], "improved": ["--preset", "improved"],
            "improved, --no-loops": ["--preset", "improved", "--no-loops"]}
# published and reference marks (mean translational relations error, m): Cartographer (Hess et al. 2016),
# the original C++ GMapping on these very files (../shared/data/reference/gmapping-cpp)
MARKS = {"intel": (0.0229, 0.0547), "aces": (0.0375, 0.0495), "mit-csail": (0.0319, 0.0541)}


def accuracy(args, tmp: Path) -> None:
    rows = ["| dataset | variant | trans. error (m) | worst seed | rot. error (deg) | matched | wall (s) | back end (s) "
            "| loops kept | data / wall | processed | peak RSS (MB) | compile (s) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for ds in args.datasets:
        log = DATA / f"{ds}.clf.gz"
        for variant in args.variants:
            opts = VARIANTS[variant]
            reps = pmap(lambda s: map_run(log, tmp / f"{ds}-{len(opts)}-{opts[1]}-{s}", *opts, "--seed", str(s),
                                          "--particles", str(args.particles)), args.seeds, args.jobs)
            rel = [r["relations"] for r in reps]
            t = median([r["trans_mean"] for r in rel])
            ts = median([r["trans_std"] for r in rel])
            ro = median([r["rot_mean_deg"] for r in rel])
            ros = median([r["rot_std_deg"] for r in rel])
            per_seed = ", ".join(f"{r['trans_mean']:.4f}" for r in rel)
            backs = [r["backend"] for r in reps]
            back = "-" if backs[0] is None else f"{median([b['seconds_total'] for b in backs]):.1f}"
            kept = "-" if backs[0] is None or backs[0]["loops"] is None else \
                f"{median([b['loops']['kept'] for b in backs]):.0f}"
            rows.append(
                f"| {ds} | {variant} | {t:.4f} ± {ts:.4f} ({per_seed}) | {max(r['trans_mean'] for r in rel):.4f} "
                f"| {ro:.2f} ± {ros:.2f} | {rel[0]['matched']}/{rel[0]['total']} "
                f"| {median([r['wall_seconds'] for r in reps]):.1f} | {back} | {kept} "
                f"| {median([r['real_time_factor'] for r in reps]):.1f} | {reps[0]['scans_processed']} "
                f"| {median([r['peak_rss_mb'] for r in reps]):.0f} | {median([r['compile_seconds'] for r in reps]):.1f} |")
            print(rows[-1], flush=True)
    seeds = " ".join(map(str, args.seeds))
    variants = "" if args.variants == list(VARIANTS) else " --variants " + " ".join(f"'{v}'" for v in args.variants)
    text = "\n".join(rows) + stamp(f"python bench/run.py accuracy --datasets {' '.join(args.datasets)} --seeds {seeds}"
                                 + variants + jobs_flag(args))
    marks = "; ".join(f"{ds} {c:.4f} / {g:.4f} m" for ds, (c, g) in MARKS.items() if ds in args.datasets)
    text += ("Translation error: median over the seeds of the mean relations error (per-seed means in brackets) "
             "± the median of the standard deviations; worst seed: the largest per-seed mean. Wall time includes "
             "reading the log; numba compile/cache load is reported apart (compile) and not included. Back end: "
             "its seconds within the wall time (graph, loop search, relocating every scan). Marks, Cartographer / "
             f"the C++ GMapping: {marks}.\n") + jobs_note(args)
    write_section(args.section or "accuracy", text)


def cost(args, tmp: Path) -> None:
    log = DATA / "intel.clf.gz"
    rows = ["| variant | ms per processed scan | processed scans | wall (s) |", "| --- | --- | --- | --- |"]
    base = None
    for n in (10, 30, 100):
        r = map_run(log, tmp / f"cost-p{n}", "--particles", str(n))
        rows.append(f"| Intel, improved, {n} particles | {r['ms_per_processed_scan']:.1f} | {r['scans_processed']} | {r['wall_seconds']:.1f} |")
        print(rows[-1], flush=True)
        base = base or r["ms_per_processed_scan"]
    # beams: a simulated hen house, 360-degree scans at 2, 1 and 0.5 degrees
    for res_deg, beams in ((2.0, 180), (1.0, 360), (0.5, 720)):
        sim = tmp / f"sim-{beams}"
        p = coopslam("simulate", "henhouse", "--size", "small", "--out", str(sim), "--quiet",
                     "--angular-resolution-deg", str(res_deg))
        if p.returncode != 0:
            raise RuntimeError(p.stderr)
        r = map_run(sim / "henhouse.clf", tmp / f"cost-b{beams}")
        rows.append(f"| small hen house, improved, 30 particles, {beams} beams | {r['ms_per_processed_scan']:.1f} | {r['scans_processed']} | {r['wall_seconds']:.1f} |")
        print(rows[-1], flush=True)
    write_section("cost", "\n".join(rows) + stamp("python bench/run.py cost"))


def memory(args, tmp: Path) -> None:
    rows = ["| log | particles | known area (m²) | peak live tiles | tile memory (MB) | one map's tiles (MB) | tiles / one map | peak RSS (MB) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for log in (DATA / "intel.clf.gz", DATA / "aces.clf.gz"):
        for n in (1, 30):
            r = map_run(log, tmp / f"mem-{log.name}-{n}", "--particles", str(n))
            one = r.get("map_tiles_best", None)
            rows.append(
                f"| {log.name} | {n} | {r['map_area_m2_known']:.0f} | {r['map_tiles_peak']} | {r['map_memory_peak_mb']:.1f} "
                f"| {r['map_tiles_best_mb']:.1f} | {r['map_tiles_peak'] / max(one, 1):.2f} | {r['peak_rss_mb']:.0f} |")
            print(rows[-1], flush=True)
    # area sweep: the same house at three lengths; the per-particle working set should not grow with area
    sweep = ["| house length (m) | known area (m²) | one map's tiles | peak live tiles | tiles / one map | (peak - one map) / particles |",
             "| --- | --- | --- | --- | --- | --- |"]
    for length in (24.7, 49.0, 98.0):
        sim = tmp / f"sim-len{length}"
        p = coopslam("simulate", "henhouse", "--out", str(sim), "--quiet", "--house-length", str(length),
                     "--row-length", f"{length - 6.7:.2f}")
        if p.returncode != 0:
            raise RuntimeError(p.stderr)
        r = map_run(sim / "henhouse.clf", tmp / f"mem-len{length}", "--no-return-free", str(NO_RETURN_FREE))
        one, peak = r["map_tiles_best"], r["map_tiles_peak"]
        sweep.append(f"| {length:.1f} | {r['map_area_m2_known']:.0f} | {one} | {peak} | {peak / max(one, 1):.2f} "
                     f"| {(peak - one) / r['particles']:.0f} |")
        print(sweep[-1], flush=True)
    text = "\n".join(rows) + "\n\n" + "\n".join(sweep) + stamp("python bench/run.py memory")
    text += ("tiles / one map: peak live tiles of all particles together over the tiles of the best particle's final "
             "map; without sharing it would be the particle count. The sweep maps the paper's house (30 particles) at "
             "three lengths (cage rows 6.7 m shorter): the last column is each particle's private working set, the "
             "tiles it changed since it last shared an ancestor.\n")
    write_section("memory", text)


def determinism(args, tmp: Path) -> None:
    log = DATA / "aces.clf.gz"
    a = map_run(log, tmp / "det-a", "--seed", "7")
    b = map_run(log, tmp / "det-b", "--seed", "7")
    ta = (tmp / "det-a" / "trajectory.tum").read_bytes()
    tb = (tmp / "det-b" / "trajectory.tum").read_bytes()
    ma = (tmp / "det-a" / "map.pgm").read_bytes()
    mb = (tmp / "det-b" / "map.pgm").read_bytes()
    text = (f"ACES, improved preset, seed 7, run twice: trajectory files identical: **{ta == tb}**, "
            f"map files identical: **{ma == mb}** (relations error {a['relations']['trans_mean']:.4f} and "
            f"{b['relations']['trans_mean']:.4f} m).\n" + stamp("python bench/run.py determinism"))
    write_section("determinism", text)


def inputs(args, tmp: Path) -> None:
    """The same Intel run read from the ROS 1 bag and from the CARMEN log, and mapped from the laser alone,
    on each of ``--seeds``: the median, with each seed's error in brackets (one seed's particle filter
    can part from another's on a small difference in the input, as the bag's float32 ranges are)."""
    rows = ["| input | odometry | trans. error (m) | rot. error (deg) | matched | wall (s) | scans |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    rel = DATA / "intel.relations"
    for name, log, opts in (("intel.clf.gz", DATA / "intel.clf.gz", ()), ("intel.bag", DATA / "intel.bag", ()),
                            ("intel.clf.gz", DATA / "intel.clf.gz", ("--odometry", "laser"))):
        def one(seed, name=name, log=log, opts=opts):
            out = tmp / f"in-{name}-{len(opts)}-{seed}"
            p = coopslam("map", str(log), "--out", str(out), "--quiet", "--seed", str(seed), *opts)
            if p.returncode != 0:
                raise RuntimeError(p.stderr)
            r = json.loads((out / "report.json").read_text())
            e = json.loads(coopslam("eval", "relations", str(out / "trajectory.tum"), str(rel), "--json").stdout)
            return r, e

        runs = pmap(one, args.seeds, args.jobs)
        med = lambda key: median([e[key] for _, e in runs])  # noqa: E731
        per_seed = ", ".join(f"{e['trans_mean']:.4f}" for _, e in runs)
        r, e = runs[0]
        rows.append(f"| {name} | {r['odometry']} | {med('trans_mean'):.4f} ± {med('trans_std'):.4f} ({per_seed}) | "
                    f"{med('rot_mean_deg'):.2f} ± {med('rot_std_deg'):.2f} | {e['matched']}/{e['total']} | "
                    f"{median([r['wall_seconds'] for r, _ in runs]):.1f} | {r['scans_read']} |")
        print(rows[-1], flush=True)
    seeds = " ".join(str(s) for s in args.seeds)
    write_section("inputs", "\n".join(rows) + stamp(f"python bench/run.py inputs --seeds {seeds}{jobs_flag(args)}")
                  + f"\nSeeds {seeds}: median over the seeds of the mean relations error (per seed in brackets) "
                  "± the median of the standard deviations; wall: median.\n" + jobs_note(args))


def odometry(args, tmp: Path) -> None:
    """Intel's odometry alone, no filter: its wheel odometry against coopslam's laser odometry, on the
    relations metric split by the time between the two poses of a relation (short ones show local
    accuracy, long ones the drift)."""
    import numpy as np

    from coopslam import pipeline
    from coopslam.config import preset
    from coopslam.datasets.base import open_dataset
    from coopslam.evaluation.relations import evaluate_relations, read_relations
    from coopslam.filter.laserodom import LaserOdometry
    from coopslam.scanpoints import scan_points
    from coopslam.types import Trajectory

    cfg = preset("improved")
    rel = read_relations(DATA / "intel.relations")
    lo = LaserOdometry(cfg.matcher, cfg.map)
    stamps, laser, wheel = [], [], []
    t0 = time.perf_counter()
    for scan in open_dataset(DATA / "intel.clf.gz", pipeline.dataset_options(cfg)):
        sp = scan_points(scan)
        laser.append(lo.step(scan.stamp, sp.pts, sp.hit, sp.sensor))
        stamps.append(scan.stamp)
        wheel.append(scan.odom)
    wall = time.perf_counter() - t0
    bands = ((0, 2), (2, 10), (10, 1e9))
    head = " | ".join(f"relations {a:g}-{b:g} s (m)" if b < 1e9 else f"relations > {a:g} s (m)" for a, b in bands)
    rows = [f"| odometry | {head} | all relations (m) | rot. error (deg) | wall (s) |",
            "| --- |" + " --- |" * (len(bands) + 3)]
    for name, poses, secs in (("wheel (from the log)", wheel, None), ("laser (coopslam)", laser, wall)):
        e = evaluate_relations(Trajectory(np.asarray(stamps), np.asarray(poses)), rel)
        dt = (rel.t2 - rel.t1)[e.matched_mask]
        cells = []
        for a, b in bands:
            s = (dt >= a) & (dt < b)
            cells.append(f"{e.trans_errors[s].mean():.3f} (median {np.median(e.trans_errors[s]):.3f}, n {s.sum()})")
        rows.append(f"| {name} | {' | '.join(cells)} | {e.trans_mean:.3f} | {e.rot_mean_deg:.2f} | "
                    f"{'–' if secs is None else f'{secs:.1f}'} |")
        print(rows[-1], flush=True)
    st = lo.stats
    text = "\n".join(rows) + stamp("python bench/run.py odometry")
    text += (f"Laser odometry: {st.scans} scans, {st.keyframes} key scans, {st.retried} matched only from another "
             f"heading, {st.rejected} rejected. Mean (median, count) translation error per relation.\n")
    write_section("odometry", text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sections", nargs="*", default=["accuracy", "cost", "memory", "determinism", "inputs", "odometry"])
    ap.add_argument("--datasets", nargs="+", default=["intel", "aces", "mit-csail"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS),
                    help="accuracy: the rows (default all)")
    ap.add_argument("--section", help="accuracy: the docs/RESULTS.md section to write (default accuracy)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--particles", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=1, help="accuracy, inputs: runs at a time (default 1)")
    args = ap.parse_args()
    if not DATA.exists():
        print(f"bench: {DATA} not found (the benchmark needs the Freiburg logs: set COOPSLAM_DATA)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="coopslam-bench-") as d:
        for section in args.sections:
            globals()[section](args, Path(d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
