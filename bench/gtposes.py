"""The hen house mapped from its ground-truth poses with coopslam's own scan insertion: what the map
itself does to the measured lengths, without any pose error.

    python bench/gtposes.py                          # paper house, seed 0, 5 cm cells
    python bench/gtposes.py --margins 0 0.03 0.06    # map.free_margin values to compare

Scans are inserted at the processed-scan rate of a run (after 1 m or 0.5 rad of true motion) into one
map with the improved preset's map settings and ``--no-return-free`` as ``bench/henhouse.py`` uses it,
then measured with ``evaluate_henhouse``. The table goes into docs/RESULTS.md between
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


def gt_map(log: Path, gt, cfg, no_return_free: float):
    from coopslam import pipeline
    from coopslam.datasets.carmen import CarmenLog
    from coopslam.mapping.grid import MapSet
    from coopslam.se2 import wrap_angle

    mc, fc = cfg.map, cfg.filter
    maps = MapSet(1, mc.resolution, mc.tile_size)
    last = None
    for scan in CarmenLog(log):
        p = gt.poses[min(int(np.searchsorted(gt.stamps, scan.stamp)), len(gt.stamps) - 1)]
        if last is not None:
            d = p - last
            if np.hypot(d[0], d[1]) < fc.linear_update and abs(wrap_angle(d[2])) < fc.angular_update:
                continue
        pts, hit, _, _ = pipeline._scan_arrays(scan, None, no_return_free)
        sensor = np.ascontiguousarray(scan.laser_offset[:2])
        maps.prepare(p[None, :], sensor, pts)
        maps.insert(0, p, sensor, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max, mc.free_margin)
        last = p
    return pipeline.map_image(maps, 0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=0.05)
    ap.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.03, 0.06])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)

    from coopslam.config import preset
    from coopslam.evaluation.henhouse import evaluate_henhouse
    from coopslam.evaluation.trajectory import read_tum
    from coopslam.sim.params import NO_RETURN_FREE, SimulationParams
    from coopslam.sim.run import simulate_henhouse
    from coopslam.sim.truth import read_truth

    rows = ["| map.free_margin (m) | house length: max, mean error (cm) | aisle width | cage-row length |",
            "| --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory(prefix="bench-gtposes-") as tmp:
        sim = simulate_henhouse(SimulationParams.preset("paper"), Path(tmp), args.seed)
        gt = read_tum(sim.groundtruth)
        truth = read_truth(sim.truth)
        for margin in args.margins:
            cfg = preset("improved").updated({"map": {"resolution": args.resolution, "free_margin": margin}})
            ev = evaluate_henhouse(truth, gt_map(sim.log, gt, cfg, NO_RETURN_FREE), gt, gt)
            cells = []
            for q in ev.quantities:
                e = np.array([ln.error for ln in q.lines], dtype=float)
                cells.append(f"{q.max_abs_error * 100:.1f}, {np.nanmean(e) * 100:+.1f} ({q.n_measured}/{len(q.lines)} lines)")
            rows.append(f"| {margin:g} | " + " | ".join(cells) + " |")
            print(rows[-1], flush=True)
    text = (f"Paper house, seed {args.seed}, {args.resolution:g} m cells, ground-truth poses, one map.\n\n" + "\n".join(rows)
            + stamp("python bench/gtposes.py"))
    if not args.no_write:
        write_section("gtposes", text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
