"""How long ``coopslam demo`` takes, and its peak memory: the figure the README gives.

    python bench/demo.py                     # paper size: a first run (kernels compiled), then a second
    python bench/demo.py --size tiny --no-write   # a check of the script (under a minute)

Each run is ``coopslam demo --out TMP --size SIZE -q`` in its own process; its wall time and its peak
RSS (``os.wait4``: that process's own) are measured. The first run compiles numba's kernels into an
empty cache folder (``NUMBA_CACHE_DIR``), as a fresh install does; the second run finds them there.
The table goes into docs/RESULTS.md between ``<!-- bench:demo -->`` markers (``--section``) and is
printed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from run import stamp, publish  # noqa: E402

PY = sys.executable


def _clock(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


def run_demo(size: str, out: Path, cache: Path) -> tuple[float, float]:
    """One ``coopslam demo``: (wall seconds, peak RSS in MB)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    t0 = time.perf_counter()
    p = subprocess.Popen([PY, "-m", "coopslam", "demo", "--out", str(out), "--size", size, "-q"], cwd=ROOT,
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise RuntimeError(f"coopslam demo --size {size}: exit {p.returncode}: {err.strip()}")
    return wall, usage.ru_maxrss / 1024  # kB on Linux


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["paper", "small", "tiny"], default="paper")
    ap.add_argument("--section", default="demo", help="the docs/RESULTS.md section to write (default demo)")
    ap.add_argument("--no-write", action="store_true", help="print only, leave docs/RESULTS.md alone")
    args = ap.parse_args(argv)
    rows = ["| run | wall | peak RSS (MB) | load average before |", "| --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory(prefix="bench-demo-") as tmp:
        cache = Path(tmp) / "numba-cache"
        cache.mkdir()
        for k, label in enumerate(("first run (kernels compiled)", "second run (kernels from the cache)")):
            load = os.getloadavg()[0]  # other work on the machine slows the run: say how much there was
            wall, rss = run_demo(args.size, Path(tmp) / f"demo{k}", cache)
            rows.append(f"| {label} | {_clock(wall)} | {rss:.0f} | {load:.1f} |")
    cmd = "python bench/demo.py" + ("" if args.size == "paper" else f" --size {args.size}")
    text = (f"`coopslam demo --size {args.size}`: three maps of the simulated house (gmapping, improved, "
            "improved --no-loops), measured, with their figures and report.html.\n\n"
            + "\n".join(rows) + "\n" + stamp(cmd))
    publish(args.section, text, no_write=args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
