"""The office floor's loop (``coopslam simulate building``): how far the odometry and the mapper are
off when the robot is back at its start, and the mapper's ATE over the whole run.

    python bench/building.py                              # office floor, plans ring and eight, seeds 0 1 2
    python bench/building.py --layouts ring --seeds 0     # quicker
    python bench/building.py --size tiny --seeds 0        # a check of the script (seconds)
    python bench/building.py --map-args="--preset gmapping" --section building-gmapping

For each plan and seed: ``coopslam simulate building``, ``coopslam map`` (the default preset, plus
``--map-args``), ``coopslam eval henhouse`` (the ATE after a rigid alignment, and the corridor widths
and building length measured in the map: how many widths come within 5 cm of the truth; a width
measured through a wall the map lost reads metres long). "Off at the return" is the distance from the
ground truth, unaligned (both start at (0, 0, 0)), at the scan where the robot is first back at its
start (:func:`coopslam.sim.building_run.loop_return`): for the odometry, the gap a loop closure has
to take out; for the mapped trajectory, what is left of it. Writes the table into docs/RESULTS.md
between ``<!-- bench:building -->`` markers (``--section``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import stamp, write_section  # noqa: E402

from coopslam.datasets.carmen import CarmenLog  # noqa: E402
from coopslam.evaluation.truth import read_truth  # noqa: E402
from coopslam.io.tum import read_tum  # noqa: E402
from coopslam.sim.building_run import loop_return  # noqa: E402

PY = sys.executable
WITHIN = 0.05  # m: a corridor width measured this close to the truth counts as right


def cli(*args: str) -> subprocess.CompletedProcess:
    p = subprocess.run([PY, "-m", "coopslam", *args], capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise RuntimeError(f"coopslam {' '.join(args)}: {p.stderr.strip()}")
    return p


def off_at_return(sim: Path, trajectory: Path | None = None) -> float:
    """Metres between a trajectory (default: the log's odometry) and the truth where the robot is back."""
    truth = read_truth(sim / "truth.yaml")
    gt = read_tum(sim / "groundtruth.tum")
    k = loop_return(gt.poses, truth.lengths["loop_length"])
    if trajectory is None:
        poses = np.array([s.odom for s in CarmenLog(sim / "building.clf")])
    else:
        poses = read_tum(trajectory).poses
    return float(np.hypot(*(poses[k, :2] - gt.poses[k, :2])))


def scaled_ate(sim: Path, trajectory: Path) -> tuple[float, float]:
    """ATE RMSE after the best similarity (rotation, translation and scale; Umeyama 1991), and that
    scale: what is left once a uniform stretch of the whole map is taken out."""
    from coopslam.evaluation.relations import nearest_index

    gt, est = read_tum(sim / "groundtruth.tum"), read_tum(trajectory)
    idx, _ = nearest_index(gt.stamps, est.stamps)
    a, b = est.poses[:, :2], gt.poses[idx, :2]
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    u, d, vt = np.linalg.svd((b - mb).T @ (a - ma) / len(a))
    sign = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
    rot = u @ sign @ vt
    scale = float(np.trace(np.diag(d) @ sign) / ((a - ma) ** 2).sum(axis=1).mean())
    moved = scale * (a - ma) @ rot.T + mb
    return float(np.sqrt(((moved - b) ** 2).sum(axis=1).mean())), scale


def one(sim: Path, out: Path, map_args: list[str]) -> dict:
    cli("map", str(sim / "building.clf"), "--out", str(out), "--quiet", *map_args)
    ev = json.loads(cli("eval", "henhouse", str(sim / "truth.yaml"), str(out / "map.yaml"),
                        str(out / "trajectory.tum"), "--json").stdout)
    rep = json.loads((out / "report.json").read_text())
    q = {d["name"]: d for d in ev["quantities"]}
    ate_s, scale = scaled_ate(sim, out / "trajectory.tum")
    loops = (rep.get("backend") or {}).get("loops") or {}
    return {
        "ate_scaled": ate_s,
        "scale": scale,
        "loops": loops.get("kept"),
        "odometry_scale": (rep.get("odometry_scale") or {}).get("scale"),
        "odometry": off_at_return(sim),
        "mapped": off_at_return(sim, out / "trajectory.tum"),
        "ate": ev["ate"]["rmse"],
        "ate_max": ev["ate"]["max"],
        "corridor_ok": sum(r["error"] is not None and abs(r["error"]) <= WITHIN for r in q["corridor_width"]["lines"]),
        "corridor_lines": len(q["corridor_width"]["lines"]),
        "length": q["building_length"]["max_abs_error"] if "building_length" in q else float("nan"),
        "wall": rep["wall_seconds"],
        "processed": rep["scans_processed"],
        "scans": rep["scans_read"],
    }


def cm(v) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{100 * v:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--layouts", nargs="+", choices=["ring", "eight"], default=["ring", "eight"])
    ap.add_argument("--size", default="office", help="coopslam simulate building --size (default office)")
    ap.add_argument("--map-args", default="", help="further `coopslam map` options, one string")
    ap.add_argument("--section", default="building", help="docs/RESULTS.md section to write")
    args = ap.parse_args()
    map_args = shlex.split(args.map_args)
    t0 = time.time()
    rows = ["| plan | seed | loop (m) | scans (processed) | odometry off at the return (m) | mapped: off at the return (m) "
            "| ATE RMSE (m) | ATE max (m) | ATE RMSE after scale (m), the scale | odometry scale learnt | loops kept "
            "| corridor widths within 5 cm | building length max err (cm) | wall (s) |",
            "|" + " --- |" * 14]
    with tempfile.TemporaryDirectory(prefix="coopslam-building-") as d:
        tmp = Path(d)
        for plan in args.layouts:
            for seed in args.seeds:
                sim = tmp / f"sim-{plan}-{seed}"
                cli("simulate", "building", "--out", str(sim), "--size", args.size, "--layout", plan,
                    "--seed", str(seed), "--quiet")
                r = one(sim, tmp / f"map-{plan}-{seed}", map_args)
                loop = read_truth(sim / "truth.yaml").lengths["loop_length"]
                rows.append(
                    f"| {plan} | {seed} | {loop:.0f} | {r['scans']} ({r['processed']}) | {r['odometry']:.2f} "
                    f"| {r['mapped']:.3f} | {r['ate']:.3f} | {r['ate_max']:.3f} | {r['ate_scaled']:.3f}, {r['scale']:.4f} "
                    f"| {'-' if r['odometry_scale'] is None else format(r['odometry_scale'], '.4f')} "
                    f"| {'-' if r['loops'] is None else r['loops']} | {r['corridor_ok']}/{r['corridor_lines']} "
                    f"| {cm(r['length'])} | {r['wall']:.0f} |"
                )
                print(rows[-1], flush=True)
    text = [f"### {args.size} floor, `coopslam map` default preset{' ' + args.map_args if args.map_args else ''}\n",
            *rows, "", f"Total {time.time() - t0:.0f} s."]
    cmd = "python bench/building.py"
    cmd += "" if args.seeds == [0, 1, 2] else " --seeds " + " ".join(map(str, args.seeds))
    cmd += "" if args.layouts == ["ring", "eight"] else " --layouts " + " ".join(args.layouts)
    cmd += "" if args.size == "office" else f" --size {args.size}"
    cmd += f' --map-args="{args.map_args}"' if args.map_args else ""
    cmd += "" if args.section == "building" else f" --section {args.section}"
    write_section(args.section, "\n".join(text) + stamp(cmd))
    return 0


if __name__ == "__main__":
    sys.exit(main())
