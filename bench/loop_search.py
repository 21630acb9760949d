"""How much faster is the branch-and-bound correlative search than the exhaustive one, on real submaps?

Submaps of ``--submap-scans`` scans (every ``--stride``-th scan from a start) of the Intel log are built
at the poses of a map of the log (``--trajectory``: an earlier run's trajectory.tum; without it,
``coopslam map`` runs first). For each submap, the first later scan (at least ``--gap`` scans on) whose
pose lies within ``--near`` m of the submap's middle scan is a revisit, as a loop closure meets it; it is
matched against the submap over ±``--window`` m and ±``--angle`` degrees around its pose shifted by a
seeded random offset (up to half the window). Per case: the exhaustive search's time, the branch and
bound's, their ratio, whether they agree (pose and score bit for bit), the nodes the branch and bound
scored against the window's candidates, and how far the found pose is from the map's.

    python bench/loop_search.py --trajectory coopslam-out/trajectory.tum    # prints the markdown table
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import data_dir  # noqa: E402  ($COOPSLAM_DATA, else the shared data beside the repository)

DATA = data_dir() / "freiburg"


def _quick_map(log: Path, out: Path, particles: int) -> Path:
    """Run ``coopslam map`` on the log and return its trajectory.tum."""
    cmd = [sys.executable, "-m", "coopslam", "map", str(log), "--out", str(out), "--particles", str(particles), "-q"]
    subprocess.run(cmd, check=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    return out / "trajectory.tum"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, default=DATA / "intel.clf.gz")
    ap.add_argument("--trajectory", type=Path, help="trajectory.tum of a map of the log (one pose per scan)")
    ap.add_argument("--particles", type=int, default=30, help="particles of the map run without --trajectory")
    ap.add_argument("--starts", type=int, nargs=3, default=[0, 2400, 200], metavar=("FIRST", "STOP", "STEP"),
                    help="first scans of the submaps: range(FIRST, STOP, STEP)")
    ap.add_argument("--submap-scans", type=int, default=10)
    ap.add_argument("--stride", type=int, default=3, help="every stride-th scan goes into a submap")
    ap.add_argument("--gap", type=int, default=500, help="a revisit is at least this many scans later")
    ap.add_argument("--near", type=float, default=1.0, help="a revisit's pose is this close to the submap (m)")
    ap.add_argument("--window", type=float, default=4.0, help="linear half window (m)")
    ap.add_argument("--angle", type=float, default=30.0, help="angular half window (degrees)")
    ap.add_argument("--depth", type=int, default=7)
    ap.add_argument("--sigma", type=float, default=0.1, help="blur of the likelihood grid (m)")
    ap.add_argument("--min-score", type=float, default=0.0)
    ap.add_argument("--voxel", type=float, default=0.05, help="scan endpoints thinned to one per voxel (m)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    sys.path.insert(0, str(ROOT / "src"))
    from coopslam.config import preset
    from coopslam.datasets.carmen import CarmenLog
    from coopslam.io.tum import read_tum
    from coopslam.filter.rbpf import voxel_subsample
    from coopslam.kernels.branchbound import branch_bound_search, brute_force_search
    from coopslam.kernels.correlative import correlative_scores, likelihood_grid
    from coopslam.mapping.grid import MapSet
    from coopslam.matching.correlative import FastCorrelativeMatcher
    from coopslam.scanpoints import scan_points
    from coopslam.se2 import compose

    with tempfile.TemporaryDirectory() as tmp:
        traj = args.trajectory or _quick_map(args.log, Path(tmp) / "map", args.particles)
        poses = read_tum(traj).poses
    starts = range(*args.starts)
    span = args.submap_scans * args.stride
    # the revisits first: they bound how much of the log is read
    cases = []
    for s in starts:
        mid = poses[s + span // 2]
        d = np.hypot(poses[:, 0] - mid[0], poses[:, 1] - mid[1])
        later = np.flatnonzero((d < args.near) & (np.arange(len(poses)) >= s + span + args.gap))
        if len(later):
            cases.append((s, int(later[0])))
    if not cases:
        print("no revisits found", file=sys.stderr)
        return 1
    last = max(j for _, j in cases)
    scans = list(itertools.islice(CarmenLog(args.log), last + 1))
    if len(poses) < len(scans):
        print("the trajectory has fewer poses than the log has scans", file=sys.stderr)
        return 1
    mc = preset("improved").map
    res = mc.resolution
    rng = np.random.default_rng(args.seed)
    half = int(np.ceil(args.window / res - 1e-9))
    window_rad = np.radians(args.angle)

    # compile (or load) the kernels outside the timings
    tiny = np.zeros((4, 4))
    warm_pts = np.zeros((1, 2))
    brute_force_search(tiny, np.zeros(2), res, warm_pts, np.zeros(3), 1, 1, np.zeros(1), 0.0)
    FastCorrelativeMatcher(tiny, np.zeros(2), res, 1).match(warm_pts, np.zeros(3), res, 0.0)

    rows = ["| submap (scans) | revisit scan | endpoints | headings | candidates | pyramid (ms) | brute force (s) "
            "| B&B (ms) | ratio | B&B nodes | agree | score (found, at map pose) | error (m, deg) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    t_bf, t_bb, ratios, agree = [], [], [], 0
    for s, j in cases:
        maps = MapSet(1, res, mc.tile_size)
        for i in range(s, s + span, args.stride):
            sp = scan_points(scans[i])
            pts, hit = sp.pts, sp.hit
            sensor = np.ascontiguousarray(scans[i].laser_offset[:2])
            maps.prepare(poses[i][None, :], sensor, pts)
            maps.insert(0, poses[i], sensor, pts, hit, mc.l_occ, mc.l_free, mc.l_min, mc.l_max, mc.free_margin)
        lo, origin = maps.dense(0, 0)
        sig = args.sigma / res
        grid = likelihood_grid(lo > mc.occupied_logodds, int(np.ceil(3 * sig)), sig)
        origin = np.array(origin)
        t0 = time.perf_counter()
        matcher = FastCorrelativeMatcher(grid, origin, res, args.depth)
        t_pyr = time.perf_counter() - t0

        sp = scan_points(scans[j])
        pts, hit = sp.pts, sp.hit
        pts = voxel_subsample(pts[hit], args.voxel)
        offset = np.array([rng.uniform(-0.5, 0.5) * args.window, rng.uniform(-0.5, 0.5) * args.window,
                           rng.uniform(-0.5, 0.5) * window_rad])
        centre = compose(poses[j], offset)
        thetas = matcher.headings(pts, window_rad)

        t0 = time.perf_counter()
        bf = brute_force_search(grid, origin, res, pts, centre, half, half, thetas, args.min_score)
        t1 = time.perf_counter()
        bb = branch_bound_search(matcher.pyramid, origin, res, pts, centre, half, half, thetas, args.min_score)
        t2 = time.perf_counter()
        same = bool(np.array_equal(bf[0], bb[0], equal_nan=True) and bf[1] == bb[1])
        agree += same
        t_bf.append(t1 - t0)
        t_bb.append(t2 - t1)
        ratios.append((t1 - t0) / (t2 - t1))
        at_map = correlative_scores(grid, origin, res, pts, poses[j], 0, np.zeros(1))[0, 0, 0]
        if np.isfinite(bb[1]):
            dth = (bb[0][2] - poses[j][2] + np.pi) % (2 * np.pi) - np.pi
            err = f"{np.hypot(*(bb[0][:2] - poses[j][:2])):.3f}, {np.degrees(dth):+.2f}"
        else:
            err = "none"
        rows.append(f"| {s}-{s + span - 1} ({args.submap_scans}) | {j} | {len(pts)} | {len(thetas)} | {bf[2]:,} "
                    f"| {t_pyr * 1e3:.0f} | {t1 - t0:.2f} | {(t2 - t1) * 1e3:.1f} | {ratios[-1]:.0f} | {bb[2]:,} "
                    f"| {'yes' if same else 'NO'} | {bb[1]:.3f}, {at_map:.3f} | {err} |")
    rows.append(f"| median | | | | | | {np.median(t_bf):.2f} | {np.median(t_bb) * 1e3:.1f} | {np.median(ratios):.0f} "
                f"| | {agree}/{len(cases)} | | |")
    print("\n".join(rows))
    print(f"\n{len(cases)} revisits of {args.log.name}: submaps of {args.submap_scans} scans (stride {args.stride}) "
          f"at the map's poses, {res} m cells, blur {args.sigma} m, depth {args.depth}; window ±{args.window} m, "
          f"±{args.angle}°, centre offset up to half of it (seed {args.seed}); min score {args.min_score}; "
          f"endpoints thinned to one per {args.voxel} m.")
    return 0 if agree == len(cases) else 1


if __name__ == "__main__":
    raise SystemExit(main())
