"""The back end replayed over a recorded run: a change to the loop search or the graph judged in seconds.

The back end only reads what the filter gives it, so a run's back end can be run again on its own.
(Where the filter went on from a solution, ``backend.reanchor_xy``, the recorded chains hold that; a
replay does not feed a changed back end's solutions back to the filter.)
``record`` maps a log with ``coopslam map`` (its input and options after ``--``) and saves what the back
end was given: each processed scan, with the best particle's trajectory *as it stood at that scan* (the
lineage the filter had then, not the final one), and the final trajectory. ``replay`` feeds those to a
fresh back end as recorded, then once per ``--set`` (the recorded configuration with one field changed,
YAML values). With the code and configuration of the recording, it gives the run's node poses to the
last bit, and the table's last column shows it. It reports the back end's seconds, the loops searched, not covered, found and kept, and
with ``--groundtruth`` (a TUM file) the nodes' ATE after a rigid alignment. Relocation and the map are
not replayed: judge a change's map with the full benches.

    coopslam simulate henhouse --out sim --seed 1
    python bench/backend_replay.py record /tmp/paper1.pkl -- sim/henhouse.clf --resolution 0.05 \\
        --export-resolution 0.025 --no-return-free 10 --export-l-free=-0.6     # the hen-house bench's recipe
    python bench/backend_replay.py replay /tmp/paper1.pkl --groundtruth sim/groundtruth.tum \\
        --set backend.loop_candidates=2 --set backend.loop_unique_ratio=0.95
"""

from __future__ import annotations

import argparse
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import coopslam.mapper as mapper_module  # noqa: E402
import coopslam.posegraph.background as background_module  # noqa: E402
import coopslam.posegraph.backend as backend_module  # noqa: E402
from coopslam.cli.main import main as coopslam_main  # noqa: E402
from coopslam.config import Config  # noqa: E402
from coopslam.evaluation.henhouse import ate  # noqa: E402
from coopslam.io.tum import read_tum  # noqa: E402
from coopslam.types import Trajectory  # noqa: E402


class _RecordingBackend(backend_module.Backend):
    """The back end a run builds, noting what it is given."""

    record: dict = {}

    def add_node(self, scan, chain):
        self.record.setdefault("scans", []).append(scan)
        self.record.setdefault("chains", []).append(np.array(chain, dtype=np.float64))
        super().add_node(scan, chain)

    def finish(self, chain):
        result = super().finish(chain)
        # the configuration as plain values: a replay reads it into the code of then, new fields at their defaults
        self.record.update(final=np.array(chain, dtype=np.float64), poses=result.poses,
                           config=self.config.model_dump(mode="json"))
        return result


def record(out: Path, map_args: list[str]) -> None:
    _RecordingBackend.record = rec = {}
    original_backend, original_finish = background_module.Backend, mapper_module.Mapper.finish

    def finish(mapper, *args, **kwargs):  # the nodes' stamps: the processed scans' of the final lineage
        rec["node_stamps"] = np.asarray(mapper._scans.stamps)[mapper.filter.best_path()[0]]
        return original_finish(mapper, *args, **kwargs)

    background_module.Backend = _RecordingBackend  # the one the Mapper's back-end thread builds
    mapper_module.Mapper.finish = finish
    try:
        with tempfile.TemporaryDirectory(prefix="coopslam-replay-") as d:
            rc = coopslam_main(["map", *map_args, "--out", d, "--quiet"])
    finally:
        background_module.Backend, mapper_module.Mapper.finish = original_backend, original_finish
    if rc != 0 or "final" not in rec:
        raise SystemExit(f"coopslam map {' '.join(map_args)}: no back end ran (exit {rc})")
    with open(out, "wb") as f:
        pickle.dump(rec, f)
    print(f"{out}: {len(rec['scans'])} nodes")


def replay(path: Path, settings: list[str], groundtruth: Path | None) -> None:
    with open(path, "rb") as f:
        rec = pickle.load(f)
    base = Config.model_validate(rec["config"])
    gt = None if groundtruth is None else read_tum(groundtruth)
    rows = ["| setting | seconds | search (s) | solutions (s) | searched | not covered | found | kept | node ATE (m) | "
            "largest node change from the run (mm) |", "|" + " --- |" * 10]
    for setting in ["", *settings]:  # as recorded first (with the recording's code its last column reads 0.00)
        config = base
        if setting:
            key, value = setting.split("=", 1)
            section, field = key.split(".")
            config = base.updated({section: {field: yaml.safe_load(value)}})
        backend_module.warm_up(config)
        be = backend_module.Backend(config)
        t0 = time.perf_counter()
        for scan, chain in zip(rec["scans"], rec["chains"]):
            be.add_node(scan, chain)
        result = be.finish(rec["final"])
        seconds = time.perf_counter() - t0
        rep, loops = result.report, result.report["loops"]
        change = 1000 * float(np.hypot(*(result.poses[:, :2] - rec["poses"][:, :2]).T).max())
        node_ate = "-"
        if gt is not None:
            a = ate(Trajectory(rec["node_stamps"], result.poses), gt)
            node_ate = "-" if a is None else f"{a.rmse:.4f}"
        s = rep["seconds"]
        rows.append(f"| {setting or 'as recorded'} | {seconds:.2f} | {s['search']:.2f} | "
                    f"{s['solve'] + s['final_solve']:.2f} | {loops['searched']} | {loops['not_covered']} | "
                    f"{loops['found']} | {loops['kept']} | {node_ate} | {change:.2f} |")
        print(rows[-1], flush=True)
    print("\n".join(rows))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("record", help="map a log and save what its back end was given")
    r.add_argument("out", type=Path)
    r.add_argument("map_args", nargs=argparse.REMAINDER, help="-- then coopslam map's input and options")
    p = sub.add_parser("replay", help="run the back end again over a recording")
    p.add_argument("recording", type=Path)
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="one more replay per --set, the recorded configuration with that one change")
    p.add_argument("--groundtruth", type=Path, help="a TUM file: the nodes' ATE")
    args = ap.parse_args()
    if args.command == "record":
        record(args.out, args.map_args[1:] if args.map_args[:1] == ["--"] else args.map_args)
    else:
        replay(args.recording, args.set, args.groundtruth)
    return 0


if __name__ == "__main__":
    sys.exit(main())
