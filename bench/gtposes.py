"""The hen house mapped from its ground-truth poses with coopslam's own scan insertion: what the map
itself does to the measured lengths, without any pose error.

    python bench/gtposes.py                                  # paper house, seed 0, the default variants
    python bench/gtposes.py --variants export_resolution=0.025 export_free_margin=0.05
                                                             # map settings to compare (key=value,...)
    python bench/gtposes.py --start-jitter 0 --shifts 0,0 0.0125,0.0125 --section gtposes-phase
                                                             # the same house under shifted grids

The scans at the processed-scan rate of a run (after 1 m or 0.5 rad of true motion) are drawn as a run
draws its exported map (``coopslam.mapping.render.render_map``), with the improved preset's map settings, ``--no-return-free`` and ``--export-l-free`` as ``bench/henhouse.py`` uses them (a variant may set ``export_l_free`` too),
written as map.pgm/map.yaml and read back (the trinary map that ``coopslam eval henhouse`` measures
in a run), then measured with ``evaluate_henhouse``. The table goes into docs/RESULTS.md between
``<!-- bench:gtposes -->`` markers and is printed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import stamp, write_section  # noqa: E402


DEFAULT_VARIANTS = ["export_free_margin=0", "export_free_margin=0.03", "export_free_margin=0.05",
                    "export_resolution=0.025,export_free_margin=0", "export_resolution=0.025,export_free_margin=0.03"]


def gt_map(log: Path, gt, cfg, no_return_free: float):
    """The exported map (:func:`coopslam.mapping.render.render_map`) of the log's scans at ``gt``'s poses."""
    from coopslam.mapping.render import render_map
    from coopslam.scanpoints import scan_points
    from coopslam.datasets.carmen import CarmenLog
    from coopslam.se2 import wrap_angle

    fc = cfg.filter
    scans, poses = [], []
    for scan in CarmenLog(log):
        p = gt.poses[min(int(np.searchsorted(gt.stamps, scan.stamp)), len(gt.stamps) - 1)]
        if poses:
            d = p - poses[-1]
            if np.hypot(d[0], d[1]) < fc.linear_update and abs(wrap_angle(d[2])) < fc.angular_update:
                continue
        sp = scan_points(scan, no_return_free=no_return_free)
        scans.append((sp.sensor, sp.pts, sp.hit))
        poses.append(p)
    return render_map(scans, np.array(poses), cfg.map)


def as_written(m, tmp: Path, mc):
    """The map as map_server (and ``coopslam eval henhouse``) reads it back from map.pgm + map.yaml,
    written with the thresholds of map settings ``mc`` as a run writes it."""
    from coopslam.io.map_server import read_map, write_map

    write_map(tmp / "gtmap", m, mc.export_occupied, mc.export_free)
    return read_map(tmp / "gtmap.yaml")


def parse_variant(text: str) -> dict:
    """'export_resolution=0.025,export_free_margin=0.03' → map settings (floats)."""
    out = {}
    for item in filter(None, text.split(",")):
        key, _, val = item.partition("=")
        out[key.strip()] = float(val)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", nargs="+", default=DEFAULT_VARIANTS,
                    help="map settings per row, key=value pairs joined by commas (improved preset otherwise)")
    ap.add_argument("--start-jitter", type=float, default=None,
                    help="the simulator's path placement jitter (m; default: the simulator's)")
    ap.add_argument("--shifts", nargs="+", default=["0,0"],
                    help="move the map grid under the house by dx,dy (m) per row: the grid phase of the walls")
    ap.add_argument("--section", default="gtposes", help="docs/RESULTS.md section to write")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)

    from coopslam.config import preset
    from coopslam.evaluation.henhouse import evaluate_henhouse
    from coopslam.evaluation.truth import read_truth
    from coopslam.io.tum import read_tum
    from coopslam.sim.params import MAP_FREE_LOGODDS, NO_RETURN_FREE, SimulationParams
    from coopslam.sim.run import simulate_henhouse

    from coopslam.types import Trajectory

    rows = ["| map settings | grid shift (cm) | house length: max, mean error (cm) | aisle width | cage-row length |",
            "| --- | --- | --- | --- | --- |"]
    params = SimulationParams.preset("paper")
    if args.start_jitter is not None:
        params = params.model_copy(update={"path": params.path.model_copy(update={"start_jitter": args.start_jitter})})
    with tempfile.TemporaryDirectory(prefix="bench-gtposes-") as tmp:
        sim = simulate_henhouse(params, Path(tmp), args.seed)
        gt = read_tum(sim.groundtruth)
        truth = read_truth(sim.truth)
        for variant in args.variants:
            cfg = preset("improved").updated({"map": {"export_l_free": MAP_FREE_LOGODDS, **parse_variant(variant)}})
            for shift in args.shifts:
                dx, dy = (float(v) for v in shift.split(","))
                # the poses moved by (dx, dy): the map's grid moves by -(dx, dy) under the house; the
                # truth follows through the alignment of the moved trajectory to the ground truth
                moved = Trajectory(gt.stamps, gt.poses + np.array([dx, dy, 0.0]))
                m = as_written(gt_map(sim.log, moved, cfg, NO_RETURN_FREE), Path(tmp), cfg.map)
                ev = evaluate_henhouse(truth, m, moved, gt)
                cells = []
                for q in ev.quantities:
                    e = np.array([ln.error for ln in q.lines], dtype=float)
                    cells.append(f"{q.max_abs_error * 100:.1f}, {np.nanmean(e) * 100:+.1f} ({q.n_measured}/{len(q.lines)} lines)")
                rows.append(f"| {variant.replace(',', ', ')} | {100 * dx:.2f}, {100 * dy:.2f} | " + " | ".join(cells) + " |")
                print(rows[-1], flush=True)
    jitter = params.path.start_jitter
    placed = f"path placed with start jitter {jitter:g} m" if jitter > 0 else "no start jitter (walls at a fixed grid phase)"
    given = sys.argv[1:] if argv is None else argv
    cmd = "python bench/gtposes.py" + " ".join([""] + [a for a in given if a != "--no-write"])
    text = (f"Paper house, seed {args.seed}, {placed}, ground-truth poses, one map, measured as written (trinary "
            "map.pgm); map settings of the improved preset and export_l_free -0.6, except those listed.\n\n" + "\n".join(rows) + stamp(cmd))
    if not args.no_write:
        write_section(args.section, text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
