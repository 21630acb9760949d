"""Benchmarks of coopslam on the Freiburg logs: accuracy, speed, memory, cost growth, determinism.

    python bench/run.py                     # everything (about 30-40 min on 2 cores)
    python bench/run.py accuracy            # one section: accuracy | cost | memory | determinism | inputs | odometry
    python bench/run.py backend-cost --datasets intel --seeds 0 1 2   # the back end's share of the wall time
    python bench/run.py accuracy --datasets intel --seeds 0 1 2
    python bench/run.py inputs --seeds 0 1 2 3 4 5 6 7 8 9 --jobs 2   # two runs at a time
    python bench/run.py gmapping-fidelity --seeds 0 1 2 --jobs 2      # the gmapping preset against C++ GMapping
    python bench/run.py gmapping-ablation --seeds 0 1 2 --jobs 2      # ... each of its GMapping behaviours undone

With ``--jobs`` above 1 (accuracy and inputs) that many runs go at once: faster through many seeds, but
each run's wall time is then measured beside the others (the tables say so).

Every run is a separate ``coopslam map`` process (so peak RSS is that run's own), reading
``freiburg/`` of the benchmark data (``$COOPSLAM_DATA``, else ``shared/data`` in the nearest folder
above the repository: :func:`data_dir`); the tables go into docs/RESULTS.md between ``<!-- bench:NAME -->`` markers
and are printed. Numbers are medians over seeds where several seeds are given.
"""

from __future__ import annotations

import argparse
import hashlib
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
REFERENCE = data_dir() / "reference" / "gmapping-cpp"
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


def publish(name: str, text: str, no_write: bool = False) -> None:
    """Print ``text`` (``no_write``), or write it as section ``name`` of docs/RESULTS.md (which prints it too)."""
    if no_write:
        print(text)
    else:
        write_section(name, text)


def stamp(cmd: str) -> str:
    return f"\nMeasured {time.strftime('%Y-%m-%d')} with `{cmd}` on {os.cpu_count()} cores.\n"


# the rows of the accuracy table: name -> `coopslam map` options
VARIANTS = {"gmapping": ["--preset", "gmapping"], "improved": ["--preset", "improved"],
            "improved, --no-loops": ["--preset", "improved", "--no-loops"]}
# published and reference marks (mean translational relations error, m): Cartographer (Hess et al. 2016),
# the original C++ GMapping on these very files (../shared/data/reference/gmapping-cpp)
MARKS = {"intel": (0.0229, 0.0547), "aces": (0.0375, 0.0495), "mit-csail": (0.0319, 0.0541)}


def front_seconds(report: dict) -> float:
    """The filter's seconds of a run, tracking the scans between processed ones included."""
    return report["filter_seconds"] + report["tracking_seconds"]


def busy_seconds(backend: dict) -> float:
    """The back end's own seconds; a report without them is of code that ran it inline, where they are
    the seconds the run waited on it."""
    return backend.get("seconds_busy", backend["seconds_total"])


def accuracy(args, tmp: Path) -> None:
    rows = ["| dataset | variant | trans. error (m) | worst seed | rot. error (deg) | matched | wall (s) | filter (s) "
            "| back end (s) | back end busy (s) | back end / filter | loops kept | data / wall | processed | peak RSS (MB) | compile (s) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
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
            front = [front_seconds(r) for r in reps]
            back = busy = share = "-"
            if backs[0] is not None:
                back = f"{median([b['seconds_total'] for b in backs]):.1f}"
                busy = f"{median([busy_seconds(b) for b in backs]):.1f}"
                share = f"{100 * median([b['seconds_total'] / f for b, f in zip(backs, front)]):.0f} %"
            kept = "-" if backs[0] is None or backs[0]["loops"] is None else \
                f"{median([b['loops']['kept'] for b in backs]):.0f}"
            rows.append(
                f"| {ds} | {variant} | {t:.4f} ± {ts:.4f} ({per_seed}) | {max(r['trans_mean'] for r in rel):.4f} "
                f"| {ro:.2f} ± {ros:.2f} | {rel[0]['matched']}/{rel[0]['total']} "
                f"| {median([r['wall_seconds'] for r in reps]):.1f} | {median(front):.1f} | {back} | {busy} | {share} | {kept} "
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
             "reading the log; numba compile/cache load is reported apart (compile) and not included. Filter: the "
             "particle filter's seconds within it, tracking the scans between processed ones included; back end: "
             "the seconds the run waited on it (its loop search and graph run on a thread beside the filter; relocating every "
             "scan comes at the end), busy: its own seconds on either thread, and the ratio of the waited seconds to the "
             "filter's per run (median). Marks, Cartographer / "
             f"the C++ GMapping: {marks}.\n") + jobs_note(args)
    write_section(args.section or "accuracy", text)


def backend_cost(args, tmp: Path) -> None:
    """What the back end adds to a run's wall time: per seed the improved preset without and with it, in
    turn, one run at a time (pairs, so that a drift of the machine's speed hits both alike)."""
    rows = ["| dataset | seeds | wall, --no-loops (s) | wall, back end on (s) | filter, --no-loops (s) "
            "| wall added / filter, per seed | median | waited / filter | busy / filter |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for ds in args.datasets:
        log = DATA / f"{ds}.clf.gz"
        pairs = []
        for s in args.seeds:
            common = ("--preset", "improved", "--seed", str(s), "--particles", str(args.particles))
            off = map_run(log, tmp / f"bc-{ds}-{s}-off", *common, "--no-loops")
            on = map_run(log, tmp / f"bc-{ds}-{s}-on", *common)
            pairs.append((off, on))
        front = [front_seconds(off) for off, _ in pairs]
        added = [(on["wall_seconds"] - off["wall_seconds"]) / f for (off, on), f in zip(pairs, front)]
        on_front = [front_seconds(on) for _, on in pairs]
        waited = [on["backend"]["seconds_total"] / f for (_, on), f in zip(pairs, on_front)]
        busy = [busy_seconds(on["backend"]) / f for (_, on), f in zip(pairs, on_front)]
        rows.append(f"| {ds} | {' '.join(map(str, args.seeds))} | {median([o['wall_seconds'] for o, _ in pairs]):.1f} "
                    f"| {median([n['wall_seconds'] for _, n in pairs]):.1f} | {median(front):.1f} "
                    f"| {', '.join(f'{100 * a:.0f} %' for a in added)} | {100 * median(added):.0f} % "
                    f"| {100 * median(waited):.0f} % | {100 * median(busy):.0f} % |")
        print(rows[-1], flush=True)
    seeds = " ".join(map(str, args.seeds))
    text = "\n".join(rows) + stamp(f"python bench/run.py backend-cost --datasets {' '.join(args.datasets)} --seeds {seeds}")
    text += ("Per seed, `--no-loops` and then the back end on, one run at a time. Wall time: reading, filtering and "
             "drawing the map, numba's compilation left out. Wall added / filter: the run's wall time with the back end "
             "less that without it, over the filter's seconds without it (tracking included). Waited / filter: the seconds "
             "the run waited on the back end (its thread, then relocation and the last solution at the end) over the "
             "filter's seconds of the same run; busy / filter: the back end's own seconds on either thread, the same way.\n")
    write_section(args.section or "backend-cost", text)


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


# -- the gmapping preset against the original C++ GMapping ------------------------------------------------

# The reference's figures that need its own map or its own clock, as its README gives them: the hen house's
# max errors (m) measured on its map, and wall time (s) and peak RSS (MB) of single runs on 2 cores.
CPP_HENHOUSE_MAX_ERROR = {"house_length": 0.957, "aisle_width": 0.461, "row_length": 0.922}
CPP_COST = {"intel": ("76-79", "336-344"), "aces": ("34.5", "380"), "mit-csail": ("55.2", "1,014"),
            "henhouse": ("81.4", "354")}
HENHOUSE_SHA256 = "ff52d7a6"  # first digits of the simulated house the reference mapped (its README)
QUANTITY_NAMES = {"house_length": "house length", "aisle_width": "aisle width", "row_length": "cage-row length"}
# the gmapping preset's GMapping behaviours, each undone in turn by gmapping-ablation: name -> (config
# changes, the inputs it can change: FLASER beam angles are not in the MIT log's 361 beams nor the hen
# house's ROBOTLASER1 lines, the written map is not in the trajectory)
FREIBURG = ("intel", "aces", "mit-csail")
ALL_INPUTS = FREIBURG + ("henhouse",)
GMAPPING_ABLATION = {
    "the gmapping preset": ({}, ALL_INPUTS),
    "filter maps clear free space (log-odds, occupied above 0)": ({"map": {"filter_free_space": True}}, ALL_INPUTS),
    "written map by log-odds": ({"map": {"export_model": "logodds"}}, ("henhouse",)),
    "a candidate cell's neighbour towards the laser must be free": ({"matcher": {"free_cell": "beam"}}, ALL_INPUTS),
    "FLASER beams pi/(n-1) apart": ({"input": {"flaser_fov_steps": "n-1"}}, ("intel", "aces")),
}


def simulated_house(tmp: Path) -> Path:
    """The paper house as the reference mapped it (``coopslam simulate henhouse``, seed 0)."""
    sim = tmp / "henhouse-sim"
    if not (sim / "henhouse.clf").exists():
        p = coopslam("simulate", "henhouse", "--out", str(sim), "--quiet")
        if p.returncode != 0:
            raise RuntimeError(p.stderr)
    digest = hashlib.sha256((sim / "henhouse.clf").read_bytes()).hexdigest()
    if not digest.startswith(HENHOUSE_SHA256):
        print(f"bench: the simulated house ({digest[:8]}) is not the one the reference mapped ({HENHOUSE_SHA256})",
              file=sys.stderr)
    return sim


def fidelity_run(name: str, tmp: Path, preset: str, seed: int, changes: dict | None = None,
                 cached_only: bool = False) -> dict | None:
    """One run of ``preset`` (plus config ``changes``) on input ``name`` (a Freiburg log or "henhouse"), with
    its scores: relations, or the hen house's max errors and ATE."""
    import yaml

    from coopslam.config import preset as preset_config

    log = simulated_house(tmp) / "henhouse.clf" if name == "henhouse" else DATA / f"{name}.clf.gz"
    # runs are named by the configuration they resolve to: a variant that equals the preset is its run
    resolved = preset_config(preset).updated(changes or {}).to_yaml()
    key = hashlib.sha256(resolved.encode()).hexdigest()[:10]
    out = tmp / f"fid-{name}-{preset}-{seed}-{key}"
    opts = ["--preset", preset, "--seed", str(seed)]
    done = out / "result.json"  # one run serves both sections of one invocation
    if done.exists():
        return json.loads(done.read_text())
    if cached_only:
        return None
    if changes:
        cfg = out.parent / f"{out.name}.yaml"
        cfg.write_text(yaml.safe_dump({"preset": preset, **changes}))
        opts += ["--config", str(cfg)]
    r = map_run(log, out, *opts)
    if name == "henhouse":
        sim = log.parent
        e = coopslam("eval", "henhouse", str(sim / "truth.yaml"), str(out / "map.yaml"), str(out / "trajectory.tum"),
                     "--json")
        ev = json.loads(e.stdout)
        r["henhouse"] = {q["name"]: q["max_abs_error"] for q in ev["quantities"]}
        r["henhouse"]["ate"] = ev["ate"]["rmse"]
    done.write_text(json.dumps(r))
    return r


def reference_scores(tmp: Path) -> dict:
    """The reference's relations errors and the hen house's ATE, from its trajectories."""
    from coopslam.evaluation.henhouse import ate
    from coopslam.io.tum import read_tum

    out = {}
    for name in ("intel", "aces", "mit-csail"):
        e = coopslam("eval", "relations", str(REFERENCE / f"{name}.tum"), str(DATA / f"{name}.relations"), "--json")
        out[name] = json.loads(e.stdout)
    sim = simulated_house(tmp)
    cpp = ate(read_tum(REFERENCE / "henhouse-demo-seed0.tum"), read_tum(sim / "groundtruth.tum"))
    out["henhouse"] = {**CPP_HENHOUSE_MAX_ERROR, "ate": cpp.rmse}
    return out


def _fidelity_runs(args, tmp: Path, preset: str, seeds, changes: dict | None = None,
                   inputs=("intel", "aces", "mit-csail", "henhouse"), henhouse_seeds=None) -> dict:
    simulated_house(tmp)  # once, before the runs that share it
    jobs = [(name, s) for name in inputs for s in (henhouse_seeds or seeds if name == "henhouse" else seeds)]
    cached_only = getattr(args, "cached_only", False)
    runs = pmap(lambda j: fidelity_run(j[0], tmp, preset, j[1], changes, cached_only), jobs, args.jobs)
    out: dict[str, list] = {}
    for (name, _), r in zip(jobs, runs):
        if r is not None:
            out.setdefault(name, []).append(r)
    return out


def gmapping_fidelity(args, tmp: Path) -> None:
    """The gmapping preset over ``--seeds`` against the original C++ GMapping (the reference trajectories
    in ../shared/data/reference/gmapping-cpp) on its four inputs, and both presets' costs beside its."""
    ref = reference_scores(tmp)
    ours = _fidelity_runs(args, tmp, "gmapping", args.seeds, henhouse_seeds=args.seeds[:1])
    seeds = " ".join(map(str, args.seeds))
    rows = [f"| input | measure | C++ GMapping | gmapping preset, median (seeds {seeds}) | ratio |",
            "| --- | --- | --- | --- | --- |"]
    for name in ("intel", "aces", "mit-csail"):
        rel = [r["relations"] for r in ours[name]]
        for key, unit in (("trans_mean", "m"), ("rot_mean_deg", "deg")):
            c, m = ref[name][key], median([x[key] for x in rel])
            per = ", ".join(f"{x[key]:.4f}" for x in rel)
            rows.append(f"| {name} | relations, mean {'translation' if unit == 'm' else 'rotation'} ({unit}) "
                        f"| {c:.4f} | {m:.4f} ({per}) | {m / c:.2f} |")
    for key in ("house_length", "aisle_width", "row_length", "ate"):
        c = ref["henhouse"][key]
        vals = [r["henhouse"][key] for r in ours["henhouse"]]
        label = f"{QUANTITY_NAMES[key]}, max error (m)" if key != "ate" else "ATE RMSE (m)"
        rows.append(f"| paper hen house (filter seed {args.seeds[0]}) | {label} | {c:.3f} | {median(vals):.3f} "
                    f"({', '.join(f'{v:.3f}' for v in vals)}) | {median(vals) / c:.2f} |")
    improved = _fidelity_runs(args, tmp, "improved", args.seeds[:1])
    cost = ["| input | C++ GMapping wall (s), peak RSS (MB) | gmapping preset wall (s) (numba compile), peak RSS (MB) "
            f"| improved preset wall (s) (numba compile), peak RSS (MB), seed {args.seeds[0]} |",
            "| --- | --- | --- | --- |"]

    def wall(runs):  # median wall time, and the compile time of the run with that wall time
        r = sorted(runs, key=lambda x: x["wall_seconds"])[(len(runs) - 1) // 2]
        return f"{r['wall_seconds']:.1f} ({r['compile_seconds']:.1f})"

    for name in ("intel", "aces", "mit-csail", "henhouse"):
        g = ours[name]
        cost.append(f"| {name} | {CPP_COST[name][0]}, {CPP_COST[name][1]} "
                    f"| {wall(g)}, {median([r['peak_rss_mb'] for r in g]):.0f} "
                    f"| {wall(improved[name])}, {improved[name][0]['peak_rss_mb']:.0f} |")
    text = "\n".join(rows) + "\n\n" + "\n".join(cost) + stamp(
        f"python bench/run.py gmapping-fidelity --seeds {seeds}{jobs_flag(args)}")
    text += ("C++ GMapping: relations errors and the hen house's ATE computed here from its trajectories "
             "(../shared/data/reference/gmapping-cpp); its hen-house max errors (measured on its own map), wall "
             "times and peak RSS as its README gives them. Ratio: ours / C++. Our wall time includes reading "
             "the input and the numba compilation where a kernel was not yet cached (the cost table's brackets); the hen house is "
             f"`coopslam simulate henhouse` (seed 0) mapped at 0.05 m with the presets' defaults, filter seed "
             f"{args.seeds[0]}; the Freiburg logs over filter seeds {seeds} (per seed in brackets).\n") + jobs_note(args)
    write_section("gmapping-fidelity", text)


def gmapping_ablation(args, tmp: Path) -> None:
    """The gmapping preset with each of its GMapping behaviours undone in turn (:data:`GMAPPING_ABLATION`):
    the Freiburg logs over ``--seeds``, the hen house on the first of them. What each one changes."""
    seeds = " ".join(map(str, args.seeds))
    hh = ("house_length", "aisle_width", "row_length", "ate")
    rows = ["| variant | Intel (m) | ACES (m) | MIT CSAIL (m) | hen house: house length, aisle width, cage-row "
            "length max error (m) | ATE (m) |", "| --- | --- | --- | --- | --- | --- |"]
    for label, (changes, inputs) in GMAPPING_ABLATION.items():
        chosen = [name for name in inputs if name in args.inputs]
        runs = _fidelity_runs(args, tmp, "gmapping", args.seeds, changes, chosen, args.seeds[:1])
        cells = []
        for name in FREIBURG:
            if len(runs.get(name, [])) < len(args.seeds):  # all seeds or none
                cells.append("same" if name not in inputs else "not run")
                continue
            vals = [r["relations"]["trans_mean"] for r in runs[name]]
            cells.append(f"{median(vals):.4f} ({', '.join(f'{v:.4f}' for v in vals)})")
        if "henhouse" in runs:
            r = runs["henhouse"][0]["henhouse"]
            cells += [" / ".join(f"{r[k]:.3f}" for k in hh[:3]), f"{r['ate']:.3f}"]
        else:
            cells += ["same" if "henhouse" not in inputs else "not run"] * 2
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
        print(rows[-1], flush=True)
    only = "" if set(args.inputs) == set(ALL_INPUTS) else " --inputs " + " ".join(args.inputs)
    only += " --cached-only" if args.cached_only else ""
    text = "\n".join(rows) + stamp(f"python bench/run.py gmapping-ablation --seeds {seeds}{only}{jobs_flag(args)}")
    text += (f"Relations: median over filter seeds {seeds} of the mean translation error (per seed in brackets). "
             f"The hen house: `coopslam simulate henhouse` (seed 0) mapped at 0.05 m, filter seed {args.seeds[0]}. "
             "\"same\": the variant cannot change that input (the MIT log's 361 beams are 0.5 degrees apart in "
             "both conventions, the hen house's ROBOTLASER1 lines give their angles; the written map is not "
             "in the trajectory); \"not run\": left out by `--inputs`, or with `--cached-only` not among the runs kept.\n"
             + jobs_note(args))
    write_section("gmapping-ablation", text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sections", nargs="*", default=["accuracy", "cost", "memory", "determinism", "inputs", "odometry"])
    ap.add_argument("--datasets", nargs="+", default=["intel", "aces", "mit-csail"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS),
                    help="accuracy: the rows (default all)")
    ap.add_argument("--section", help="accuracy, backend-cost: the docs/RESULTS.md section to write (default: the section's name)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--particles", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=1,
                    help="accuracy, inputs, gmapping-fidelity, gmapping-ablation: runs at a time (default 1)")
    ap.add_argument("--inputs", nargs="+", choices=ALL_INPUTS, default=list(ALL_INPUTS),
                    help="gmapping-ablation: the inputs its variants run on (default all four)")
    ap.add_argument("--cached-only", action="store_true",
                    help="gmapping-ablation: start no run, tabulate the runs found in --work (\"not run\" for the rest)")
    ap.add_argument("--work", type=Path, default=None,
                    help="folder for the runs, kept (default: a temporary one); gmapping-fidelity and "
                         "gmapping-ablation reuse the runs they find there")
    args = ap.parse_args()
    if not DATA.exists():
        print(f"bench: {DATA} not found (the benchmark needs the Freiburg logs: set COOPSLAM_DATA)", file=sys.stderr)
        return 2
    if args.work is not None:  # kept, and its finished runs reused (gmapping-fidelity, gmapping-ablation)
        args.work.mkdir(parents=True, exist_ok=True)
        for section in args.sections:
            globals()[section.replace("-", "_")](args, args.work)
        return 0
    with tempfile.TemporaryDirectory(prefix="coopslam-bench-") as d:
        for section in args.sections:
            globals()[section.replace("-", "_")](args, Path(d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
