"""The measuring lines against a map drawn from the ground-truth poses: which lines a run can measure.

For each seed the house is simulated, its processed-rate scans (after 1 m or 0.5 rad of true motion)
drawn at their true poses as a run draws its exported map (``bench/gtposes.py``: the demo's map
settings, 2.5 cm cells, ``--export-l-free -0.6``, ``--no-return-free 10``), written and read back as
map.pgm, and measured along every checked line of the house, and along the lines the truth file keeps
(:func:`coopslam.sim.run.measurable_lines`). A map without pose error should measure every length to
within about a cell; a line that reads metres off there measures a gap in the data, not the map.

    python bench/truthlines.py --size tiny --seeds 0 1 2 3 4 5
    python bench/truthlines.py --size small --seeds 0 1 2 --no-write

The table goes into docs/RESULTS.md between ``<!-- bench:truthlines-SIZE -->`` markers and is printed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from gtposes import as_written, gt_map  # noqa: E402
from run import stamp, publish  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["tiny", "small", "paper"], default="tiny")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--no-write", action="store_true", help="print only, leave docs/RESULTS.md alone")
    args = ap.parse_args(argv)

    import coopslam.sim.run as sim_run
    from coopslam.config import preset
    from coopslam.evaluation.henhouse import evaluate_henhouse
    from coopslam.evaluation.truth import read_truth
    from coopslam.io.tum import read_tum
    from coopslam.sim.params import MAP_FREE_LOGODDS, MAP_RESOLUTION, NO_RETURN_FREE, SimulationParams

    cfg = preset("improved").updated({"map": {"export_resolution": MAP_RESOLUTION, "export_l_free": MAP_FREE_LOGODDS}})
    params = SimulationParams.preset(args.size)
    keep = sim_run.measurable_lines
    rows = ["| seed | lines | house length max (cm) | aisle width max (cm) | cage-row length max (cm) | "
            "cage-row lines off by more than 5 cm |", "| --- | --- | --- | --- | --- | --- |"]
    for seed in args.seeds:
        for label, select in (("every checked line", lambda house, lines, route, p: lines), ("kept", keep)):
            sim_run.measurable_lines = select
            try:
                with tempfile.TemporaryDirectory(prefix="bench-truthlines-") as tmp:
                    sim = sim_run.simulate_henhouse(params, Path(tmp), seed)
                    gt, truth = read_tum(sim.groundtruth), read_truth(sim.truth)
                    ev = evaluate_henhouse(truth, as_written(gt_map(sim.log, gt, cfg, NO_RETURN_FREE), Path(tmp), cfg.map))
            finally:
                sim_run.measurable_lines = keep
            q = {x.name: x for x in ev.quantities}
            rows_q = q["row_length"]
            off = [r.label for r in rows_q.lines if not (np.isfinite(r.error) and abs(r.error) <= 0.05)]
            rows.append(f"| {seed} | {label} ({sum(len(x.lines) for x in ev.quantities)}) | "
                        + " | ".join(f"{q[n].max_abs_error * 100:.1f}" for n in ("house_length", "aisle_width", "row_length"))
                        + f" | {', '.join(off) or '-'} |")
            print(rows[-1], flush=True)
    given = sys.argv[1:] if argv is None else argv
    cmd = "python bench/truthlines.py" + " ".join([""] + [a for a in given if a != "--no-write"])
    text = (f"House `{args.size}`, a map drawn from the ground-truth poses (2.5 cm cells, export_l_free -0.6, "
            "no_return_free 10) measured as written, along every checked line and along the lines the truth "
            "file keeps (`coopslam.sim.run.measurable_lines`).\n\n" + "\n".join(rows) + stamp(cmd))
    publish(f"truthlines-{args.size}", f"## Measuring lines a run can measure (house `{args.size}`)\n\n"
                      "A face the route only glimpses (the first row's near end, when an odd count of aisles brings "
                      "the route back along the far cross aisle) is left out of the truth file unless at least two "
                      "processed scans see it with beams at most one measuring cell apart "
                      "(`coopslam.sim.run.measurable_lines`).\n\n" + text, no_write=args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
