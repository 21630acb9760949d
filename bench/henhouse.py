"""The hen-house experiment of the paper (Tables 2-4): lengths measured in maps of a simulated house.

    python bench/henhouse.py                          # paper house, seeds 0 1 2, both presets (and the
                                                      # improved one with --no-loops); + second house
    python bench/henhouse.py --seeds 0 --no-second    # quicker
    python bench/henhouse.py --no-second --filter-seeds 0 1 2 --section henhouse-seeds   # 9 maps a preset

For each seed: ``coopslam simulate henhouse`` (the paper's 98.00 m house, 91.30 m cage rows, 0.82 m
aisles), ``coopslam map`` with each preset, and with the improved preset and ``--no-loops`` (without its
loop-closing back end, :mod:`coopslam.posegraph`: the paper's method alone; ``--presets-only`` leaves
that row out) (all with ``--no-return-free``, see
:data:`coopslam.sim.params.NO_RETURN_FREE`, and ``--export-l-free``, see
:data:`coopslam.sim.params.MAP_FREE_LOGODDS`), ``coopslam eval henhouse``. The second house has other
dimensions (60 m, 5 rows, 1.0 m aisles) and harsher odometry (1.5 % scale error, 0.1 deg/m heading
drift). Writes the tables into docs/RESULTS.md between ``<!-- bench:henhouse -->`` markers.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import stamp, write_section  # noqa: E402

from coopslam.sim.params import MAP_FREE_LOGODDS, MAP_RESOLUTION, NO_RETURN_FREE  # noqa: E402

PY = sys.executable
QUANTITIES = [("house_length", "house length"), ("aisle_width", "aisle width"), ("row_length", "cage-row length")]
PAPER = {"gmapping": {"house_length": (0.090, 0.0053), "aisle_width": (0.052, 0.0015), "row_length": (0.105, 0.0050)},
         "improved": {"house_length": (0.034, 0.0004), "aisle_width": (0.025, 0.0003), "row_length": (0.034, 0.0007)}}
SECOND = ["--house-length", "60", "--row-length", "54.3", "--rows", "5", "--aisle-width", "1.0",
          "--scale-error", "0.015", "--heading-drift-deg-per-m", "0.1"]


def cli(*args: str) -> subprocess.CompletedProcess:
    p = subprocess.run([PY, "-m", "coopslam", *args], capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise RuntimeError(f"coopslam {' '.join(args)}: {p.stderr.strip()}")
    return p


# the rows of a table: name -> (preset, further `coopslam map` options)
VARIANTS = {"gmapping": ("gmapping", []), "improved": ("improved", []),
            "improved, --no-loops": ("improved", ["--no-loops"])}


def one(sim: Path, out: Path, preset: str, resolution: float, export_resolution: float, filter_seed: int = 0,
        extra: list[str] | None = None) -> dict:
    cli("map", str(sim / "henhouse.clf"), "--out", str(out), "--quiet", "--preset", preset,
        "--resolution", str(resolution), "--export-resolution", str(export_resolution),
        "--no-return-free", str(NO_RETURN_FREE), "--seed", str(filter_seed), "--export-l-free", str(MAP_FREE_LOGODDS),
        *(extra or []))
    ev = json.loads(cli("eval", "henhouse", str(sim / "truth.yaml"), str(out / "map.yaml"),
                        str(out / "trajectory.tum"), "--json").stdout)
    rep = json.loads((out / "report.json").read_text())
    q = {d["name"]: d for d in ev["quantities"]}
    return {"q": q, "ate": ev["ate"]["rmse"] if ev.get("ate") else float("nan"), "wall": rep["wall_seconds"],
            "rss": rep["peak_rss_mb"], "odometry_scale": (rep.get("odometry_scale") or {}).get("scale")}


def table(results: dict[str, list[dict]], with_paper: bool) -> list[str]:
    head = "| preset | " + " | ".join(f"{t} max (cm) | {t} MSE (m²)" for _, t in QUANTITIES) + " | ATE RMSE (m) | wall (s) | peak RSS (MB) |"
    rows = [head, "|" + " --- |" * (2 * len(QUANTITIES) + 4)]
    if with_paper:
        for p in ("gmapping", "improved"):
            cells = " | ".join(f"{100 * PAPER[p][k][0]:.1f} | {PAPER[p][k][1]:.4f}" for k, _ in QUANTITIES)
            rows.append(f"| paper: {p} | {cells} | – | – | – |")
    for preset, runs in results.items():
        cells = []
        for k, _ in QUANTITIES:
            mx = [r["q"][k]["max_abs_error"] for r in runs]
            ms = [r["q"][k]["mse"] for r in runs]
            cells.append(f"{100 * statistics.median(mx):.1f} ({', '.join(f'{100 * v:.1f}' for v in mx)}) | "
                         f"{statistics.median(ms):.4f}")
        rows.append(f"| ours: {preset} | {' | '.join(cells)} | {statistics.median(r['ate'] for r in runs):.3f} "
                    f"| {statistics.median(r['wall'] for r in runs):.0f} | {statistics.median(r['rss'] for r in runs):.0f} |")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2],
                    help="the paper house's seeds (default 0 1 2; none: the second house only)")
    ap.add_argument("--filter-seeds", nargs="+", type=int, default=[0],
                    help="the filter's seeds, each mapping every house seed (default 0). One house maps "
                         "differently with each: judge a change over several (docs/RESULTS.md, \"A direction check on PL-ICP's pairs\")")
    ap.add_argument("--resolution", type=float, default=0.05, help="the filter's cells")
    ap.add_argument("--export-resolution", type=float, default=MAP_RESOLUTION, help="the written (measured) map's cells")
    ap.add_argument("--no-second", action="store_true", help="skip the second house")
    ap.add_argument("--start-jitter", type=float, default=None,
                    help="the simulator's path placement jitter (m; default: the simulator's, 0.05; 0: every wall "
                         "at a fixed phase of the grid, the setting of the tables measured before 2026-12-14)")
    ap.add_argument("--scale-error", type=float, default=None,
                    help="the paper house's odometry scale error (default: the simulator's, 0.005). The improved "
                         "preset's along-aisle scale depends on it (docs/RESULTS.md, \"The along-aisle scale is a balance\"): judge "
                         "a change at 0 and -0.005 too")
    ap.add_argument("--improved-config", metavar="YAML",
                    help="a configuration file for the improved preset's rows (coopslam map --config)")
    ap.add_argument("--presets-only", action="store_true",
                    help="the two presets' rows only (not the improved preset with --no-loops)")
    ap.add_argument("--second-seeds", type=int, nargs="+", default=[0], help="the second house's seeds")
    ap.add_argument("--mesh-pass", type=float, default=None,
                    help="the chance a beam passes a cage face, both houses (default: the simulator's)")
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS),
                    help="the rows to run (default all)")
    ap.add_argument("--section", default="henhouse", help="docs/RESULTS.md section to write")
    args = ap.parse_args()
    one_filter_seed = args.filter_seeds == [0]  # the tables of before --filter-seeds: titles as they were
    t0 = time.time()
    text = []
    with tempfile.TemporaryDirectory(prefix="coopslam-henhouse-") as d:
        tmp = Path(d)
        odometry, scale = "", []
        if args.scale_error is not None:
            odometry = f", {100 * args.scale_error:g} % odometry scale error"
            scale = ["--scale-error", str(args.scale_error)]
        mesh = [] if args.mesh_pass is None else ["--mesh-pass", str(args.mesh_pass)]
        odometry += "" if args.mesh_pass is None else f", mesh pass {args.mesh_pass:g}"
        houses = [(f"paper house (98.00 m, cage rows 91.30 m, aisles 0.82 m{odometry})", scale + mesh, args.seeds)]
        houses = [h for h in houses if h[2]]
        if not args.no_second:
            houses.append(("second house (60 m, 5 rows, 1.0 m aisles, 1.5 % odometry scale error, 0.1°/m drift"
                           + ("" if args.mesh_pass is None else f", mesh pass {args.mesh_pass:g}") + ")",
                           SECOND + mesh, args.second_seeds))
        # the improved rows' configuration file, absolute: the CLI runs from the repository root
        improved_extra = ["--config", str(Path(args.improved_config).resolve())] if args.improved_config else []
        for h, (title, extra, seeds) in enumerate(houses):
            results: dict[str, list[dict]] = {v: [] for v, (_, options) in VARIANTS.items()
                                             if v in args.variants and not (args.presets_only and options)}
            for seed in seeds:
                sim = tmp / f"sim-{h}-{seed}"
                jitter = [] if args.start_jitter is None else ["--start-jitter", str(args.start_jitter)]
                cli("simulate", "henhouse", "--out", str(sim), "--seed", str(seed), "--quiet", *extra, *jitter)
                for fseed in args.filter_seeds:
                    for k, variant in enumerate(results):
                        preset, options = VARIANTS[variant]
                        if preset == "improved":
                            options = [*options, *improved_extra]
                        r = one(sim, tmp / f"map-{h}-{seed}-{fseed}-{k}", preset, args.resolution,
                                args.export_resolution, fseed, options)
                        results[variant].append(r)
                        print(title[:12], seed, fseed, variant,
                              {k: round(v["max_abs_error"], 3) for k, v in r["q"].items()}, "ATE", round(r["ate"], 3),
                              "odometry scale", r["odometry_scale"] and round(r["odometry_scale"], 5), flush=True)
            placed = ("path placed at a random sub-cell offset per seed" if args.start_jitter is None
                      else f"start jitter {args.start_jitter:g} m" if args.start_jitter > 0
                      else "no start jitter: walls at a fixed grid phase")
            fseeds = "" if one_filter_seed else f" × filter seeds {' '.join(map(str, args.filter_seeds))}"
            text.append(f"### {title}, seeds {' '.join(map(str, seeds))}{fseeds}, filter {args.resolution} m cells, "
                        f"map {args.export_resolution} m cells, {placed}\n")
            text += table(results, with_paper=title.startswith("paper"))
            text.append("")
    per = "per seed" if one_filter_seed else "per run, house seed by house seed, filter seeds within each"
    text.append(f"Max error: median over the runs ({per} in brackets); MSE: median over the runs. "
                f"Total {time.time() - t0:.0f} s.")
    cmd = "python bench/henhouse.py" + (" --seeds " + " ".join(map(str, args.seeds)) if args.seeds != [0, 1, 2] else "")
    cmd += "" if one_filter_seed else " --filter-seeds " + " ".join(map(str, args.filter_seeds))
    cmd += " --no-second" if args.no_second else ""
    cmd += "" if args.second_seeds == [0] or args.no_second else " --second-seeds " + " ".join(map(str, args.second_seeds))
    cmd += "" if args.mesh_pass is None else f" --mesh-pass {args.mesh_pass:g}"
    cmd += " --presets-only" if args.presets_only else ""
    cmd += "" if args.variants == list(VARIANTS) else " --variants " + " ".join(f"'{v}'" for v in args.variants)
    cmd += f" --improved-config {args.improved_config}" if args.improved_config else ""
    cmd += "" if args.scale_error is None else f" --scale-error {args.scale_error:g}"
    cmd += "" if args.start_jitter is None else f" --start-jitter {args.start_jitter:g}"
    cmd += "" if args.section == "henhouse" else f" --section {args.section}"
    write_section(args.section, "\n".join(text) + stamp(cmd))
    return 0


if __name__ == "__main__":
    sys.exit(main())
