"""Can the matcher hold a scan *along* the office floor's corridors? An isolated experiment.

The office floor of ``coopslam simulate building`` is mapped from its ground-truth poses (the scans at
the filter's processed-scan rate). Every ``--every`` metres along the route, the scan there is matched
against that map with the improved preset's matcher (coarse start, prior and all), from its true pose
moved ``--offset`` metres forward and back along the heading, the prior held at that start as the
odometry's prediction would be. Per variant of the matcher, and apart for the stations where the
corridor's far end lies beyond the laser (the beam straight ahead has no return) and those where it is
in reach: the median information along the heading (the match's J^T J with the prior, in units of one
pair), the median error left along the heading, and the share of matches brought back within 1 cm.
A matcher that holds the corridor brings every start back near 0; one that follows its prior stays
at the offset.

    python bench/corridor_hold.py                       # writes the "corridor-hold" section of docs/RESULTS.md
    python bench/corridor_hold.py --variants '' trim_fraction=0 prior_weight_xy=0 --no-write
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
from building import cli  # noqa: E402
from run import publish, stamp  # noqa: E402

DEFAULT_VARIANTS = ["", "trim_fraction=0", "prior_weight_xy=0"]


def parse_variant(text: str) -> dict:
    """'trim_fraction=0,prior_weight_xy=1.5' -> matcher changes (ints where they read as ints)."""
    out: dict = {}
    for item in filter(None, text.split(",")):
        key, _, val = item.partition("=")
        val = val.strip()
        out[key.strip()] = int(val) if val.lstrip("-").isdigit() else float(val)
    return out


def truth_scans(sim: Path, cfg):
    """Every scan of the log with its true pose, and the processed-rate subset (the map's scans)."""
    from coopslam.datasets.carmen import CarmenLog
    from coopslam.io.tum import read_tum
    from coopslam.scanpoints import scan_points
    from coopslam.se2 import wrap_angle

    gt = read_tum(sim / "groundtruth.tum")
    every, drawn, drawn_poses = [], [], []
    for scan in CarmenLog(sim / "building.clf"):
        pose = gt.poses[min(int(np.searchsorted(gt.stamps, scan.stamp)), len(gt.stamps) - 1)]
        sp = scan_points(scan)
        every.append((pose, sp, end_out_of_reach(scan)))
        if drawn_poses:
            d = pose - drawn_poses[-1]
            if np.hypot(d[0], d[1]) < cfg.filter.linear_update and abs(wrap_angle(d[2])) < cfg.filter.angular_update:
                continue
        drawn.append((sp.sensor, sp.pts, sp.hit))
        drawn_poses.append(pose)
    return every, drawn, np.array(drawn_poses)


def end_out_of_reach(scan) -> bool:
    """True where the beam nearest straight ahead (of the laser) has no return."""
    ahead = int(np.argmin(np.abs(scan.angles() + scan.laser_offset[2])))
    r = scan.ranges[ahead]
    return not (np.isfinite(r) and scan.range_min < r < scan.range_max)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--layout", default="ring", choices=("ring", "eight"))
    ap.add_argument("--every", type=float, default=2.0, help="metres of route between two stations")
    ap.add_argument("--offset", type=float, default=0.05, help="start this far ahead of and behind the truth, m")
    ap.add_argument("--variants", nargs="+", default=DEFAULT_VARIANTS,
                    help="matcher changes per row, key=value pairs joined by commas ('': the preset)")
    ap.add_argument("--section", default="corridor-hold")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()

    from coopslam.config import preset
    from coopslam.filter.rbpf import select_match_points
    from coopslam.mapping.render import draw_scans
    from coopslam.matching.base import make_matcher

    t0 = time.perf_counter()
    base = preset("improved")
    with tempfile.TemporaryDirectory() as tmp:
        sim = Path(tmp) / "sim"
        cli("simulate", "building", "--out", str(sim), "--seed", str(args.seed), "--layout", args.layout, "--quiet")
        every, drawn, drawn_poses = truth_scans(sim, base)
    maps = draw_scans(drawn, drawn_poses, base.map)
    route = np.r_[0.0, np.cumsum(np.hypot(*np.diff(np.array([p[:2] for p, _, _ in every]), axis=0).T))]
    stations = sorted({int(np.searchsorted(route, s)) for s in np.arange(args.every / 2, route[-1], args.every)})
    far = np.array([every[i][2] for i in stations])

    rows = ["| matcher | far end out of reach: along information | error left (cm) | held within 1 cm "
            "| far end in reach: along information | error left (cm) | held within 1 cm |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for text in args.variants:
        cfg = base.updated({"matcher": parse_variant(text)}) if text else base
        matcher = make_matcher(cfg.matcher, cfg.map)
        info, left = [], []
        for i in stations:
            pose, sp, _ = every[i]
            pts = select_match_points(sp.pts, sp.hit, cfg.matcher)
            u = np.array([np.cos(pose[2]), np.sin(pose[2])])
            h = matcher.information(maps.tables[0], maps.data, maps.geom, pose, pts)
            info.append(u @ h[:2, :2] @ u)
            ends = []
            for off in (args.offset, -args.offset):
                start = pose.copy()
                start[:2] += off * u
                r = matcher.match(maps.tables[0], maps.data, maps.geom, start, sp.sensor, pts)
                ends.append(abs((np.asarray(r.pose[:2]) - pose[:2]) @ u))
            left.append(ends)
        info, left = np.array(info), np.array(left)
        cells = []
        for sel in (far, ~far):
            cells += [f"{np.median(info[sel]):.1f}", f"{100 * np.median(left[sel]):.1f}",
                      f"{100 * np.mean(left[sel] < 0.01):.0f} %"]
        rows.append(f"| {text or 'improved preset'} | " + " | ".join(cells) + " |")
    text = "\n".join(rows) + (
        f"\n\nOffice floor `{args.layout}`, seed {args.seed}: {len(stations)} stations every {args.every:g} m "
        f"({int(far.sum())} with the far end out of reach), each matched from {args.offset * 100:.0f} cm ahead and "
        f"behind its true pose on a map drawn from the true poses; the information includes the prior "
        f"(`matcher.prior_weight_xy`, 3 in the preset). Took {time.perf_counter() - t0:.0f} s.\n"
        + stamp("python bench/corridor_hold.py" + (f" --seed {args.seed}" if args.seed else "")))
    publish(args.section, text, no_write=args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
