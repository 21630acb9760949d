"""Can PL-ICP hold the robot's position *along* a hen-house aisle? An isolated experiment.

A map is built from ground-truth poses of the simulated paper house (every ``--step``-th scan, 1 m apart
like the filter's updates), and later scans are matched against it with PL-ICP alone (no coarse search,
no prior: only what the scan says) from starts shifted along the aisle by ``--starts`` metres. Printed
per variant of the matching rules: the mean and spread of the final along-aisle error from each start.
A matcher that holds the aisle brings every start back near 0; one that cannot leaves it where it began.

    python bench/alongaisle.py            # writes the "alongaisle" section of docs/RESULTS.md
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import publish  # noqa: E402  (the shared RESULTS.md section writer)

# (label, matcher changes, free-space margin of the map)
CENSI = {"line_points": 2, "voxel": None}  # two nearest means, every endpoint
VARIANTS = [
    ("two nearest, trimming 10 % (the default)", {**CENSI, "trim_fraction": 0.1}, 0.0),
    ("two nearest, no trimming", {**CENSI, "trim_fraction": 0.0}, 0.0),
    ("5 cm voxels, trimming 10 %", {"line_points": 2, "voxel": 0.05, "trim_fraction": 0.1}, 0.0),
    ("fitted lines (5 means), trimming 10 %", {"line_points": 5, "voxel": None, "trim_fraction": 0.1}, 0.0),
    ("5 cm voxels, fitted lines (5 means), trimming 10 % (improved preset)",
     {"line_points": 5, "voxel": 0.05, "trim_fraction": 0.1}, 0.0),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scans", type=int, default=1600, help="scans of the run used (10 Hz: 160 s, ~60 m of aisle)")
    ap.add_argument("--step", type=int, default=10, help="every step-th scan goes into the map")
    ap.add_argument("--every", type=int, default=50, help="every every-th scan is matched")
    ap.add_argument("--starts", type=float, nargs="+", default=[-0.1, 0.0, 0.1])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()

    from coopslam.config import preset
    from coopslam.datasets.carmen import CarmenLog
    from coopslam.filter.rbpf import voxel_subsample
    from coopslam.io.tum import read_tum
    from coopslam.mapping.grid import MapSet
    from coopslam.matching.base import make_matcher
    from coopslam.scanpoints import scan_points
    from coopslam.sim.params import SimulationParams
    from coopslam.sim.run import simulate_henhouse

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        simulate_henhouse(SimulationParams.preset("paper"), tmp, args.seed)
        gt = read_tum(Path(tmp) / "groundtruth.tum").poses
        scans = list(itertools.islice(CarmenLog(Path(tmp) / "henhouse.clf"), args.scans + 1))
    base = preset("improved")
    mc = base.map
    arrays = [(sp.pts, sp.hit) for sp in map(scan_points, scans)]
    rows = ["| matching rules | " + " | ".join(f"start {s:+.2f} m" for s in args.starts) + " |",
            "| --- |" + " --- |" * len(args.starts)]
    for label, changes, margin in VARIANTS:
        cfg = base.matcher.model_copy(update={"coarse_refinements": 0, "prior_weight_xy": 0.0,
                                              "prior_weight_theta": 0.0, **changes})
        matcher = make_matcher(cfg, mc)
        maps = MapSet(1, mc.resolution)
        err = {s: [] for s in args.starts}
        for i in range(0, args.scans + 1, args.step):
            pts, hit = arrays[i]
            sensor = np.ascontiguousarray(scans[i].laser_offset[:2])
            if i >= 100 and i % args.every == 0:  # match before inserting: the scan is not in the map yet
                for s in args.starts:
                    r = matcher.match(maps.tables[0], maps.data, maps.geom, gt[i] + np.array([s, 0.0, 0.0]), sensor,
                                      voxel_subsample(pts[hit], cfg.voxel))
                    err[s].append(r.pose[0] - gt[i][0])
            maps.prepare(gt[i][None, :], sensor, pts)
            maps.insert(0, gt[i], sensor, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max, margin)
        cells = [f"{np.mean(err[s]) * 100:+.1f} ± {np.std(err[s]) * 100:.1f} cm" for s in args.starts]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    n = len(err[args.starts[0]])
    text = "\n".join(rows) + (
        f"\n\nFinal along-aisle error (mean ± std over {n} scans, first {args.scans} scans of the paper house, "
        f"seed {args.seed}; map from ground truth every {args.step} scans; PL-ICP alone: no coarse search, no prior). "
        f"Took {time.perf_counter() - t0:.0f} s.\n"
        f"\nMeasured {time.strftime('%Y-%m-%d')} with `python bench/alongaisle.py`.\n")
    publish("alongaisle", text, no_write=args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
