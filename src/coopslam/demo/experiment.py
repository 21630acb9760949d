"""The hen-house experiment end to end: simulate the house, map it with each preset, measure the maps.

Output folder::

    sim/                      henhouse.clf, groundtruth.tum, truth.yaml (coopslam.sim.run)
    gmapping/, improved/      each preset's run (coopslam.pipeline outputs: map.pgm/.yaml, trajectory.tum, ...)
    improved-no-loops/        the improved preset's without its loop-closing back end (coopslam map --no-loops):
                              the filter alone
    maps.png                  the maps, with the true outline of the house
    errors_<quantity>.png     measurement errors, one panel per run, in cm (the paper's Figures 13–15)
    path_errors.png           position error along the path after rigid alignment: odometry and each run
    tables.md, tables.txt     the comparison tables (Markdown) and each run's tables (text)
    evaluation.json           everything measured, per run
    report.html               one self-contained page of all of it, with the command, the version and the
                              configuration of each run
"""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..evaluation.henhouse import HenhouseEvaluation, evaluate_henhouse, format_tables
from ..sim.params import MAP_FREE_LOGODDS, MAP_RESOLUTION, NO_RETURN_FREE, SimulationParams

__all__ = ["DemoResult", "run_demo", "VARIANTS"]

# the demo's runs: name -> (preset, configuration changes). The improved preset closes loops with a pose
# graph (docs/RESULTS.md, "Loop closure"); the third run is the filter alone, without it
VARIANTS = {"gmapping": ("gmapping", {}), "improved": ("improved", {}),
            "improved-no-loops": ("improved", {"backend": {"enabled": False}})}

Say = Callable[[str], None]

# what each run's folder holds (coopslam.pipeline's outputs), for the report's list of files
RUN_FILES = ("map.yaml", "map.pgm", "map.png", "trajectory.tum", "config.yaml", "report.json")
_FILE_NOTES = {
    "sim/henhouse.clf": "the simulated log (CARMEN: ODOM + ROBOTLASER1)",
    "sim/groundtruth.tum": "the robot's true poses at the scan stamps (TUM)",
    "sim/truth.yaml": "the truth: true lengths, measuring lines, the outline",
    "maps.png": "the maps with the true outline",
    "path_errors.png": "position error along the path, the odometry and each run",
    "tables.md": "the comparison tables (Markdown)",
    "tables.txt": "each run's tables (text)",
    "evaluation.json": "everything measured, per run",
    "report.html": "this page",
    "map.yaml": "the map (map_server / Nav2: PGM + YAML)",
    "map.pgm": "the map's image (0 occupied, 254 free, 205 unknown)",
    "map.png": "the map with the trajectory",
    "trajectory.tum": "one pose per scan, map frame (TUM, for evo)",
    "config.yaml": "the full configuration of the run (coopslam map --config)",
    "report.json": "the run's report: scans, resamplings, timing, memory",
}


def _describe(rel: str) -> str:
    if rel.startswith("errors_"):
        return f"the {rel[7:-4].replace('_', ' ')} errors, one panel per run"
    return _FILE_NOTES.get(rel, _FILE_NOTES.get(rel.rsplit("/", 1)[-1], ""))


def _changes(cfg, base) -> list[tuple[str, object]]:
    """(section.key, value) where ``cfg`` differs from ``base``, in the configuration's order."""
    a, b = cfg.model_dump(), base.model_dump()
    return [(f"{section}.{k}", v) for section, values in a.items() if isinstance(values, dict)
            for k, v in values.items() if v != b[section][k]]


def _command(out: Path, size: str, seed: int, presets: Sequence[str], particles: int | None) -> str:
    """The ``coopslam demo`` command line that runs this experiment again."""
    cmd = f"coopslam demo --out {shlex.quote(str(out))} --size {size} --seed {seed}"
    if particles is not None:
        cmd += f" --particles {particles}"
    if tuple(presets) != tuple(VARIANTS):
        cmd += f"  (runs {', '.join(presets)} only: run_demo(presets=...))"
    return cmd


@dataclass(frozen=True)
class DemoResult:
    out_dir: Path
    evaluations: dict[str, HenhouseEvaluation]
    files: dict[str, Path]
    seconds: dict[str, float]


def run_demo(
    out_dir: str | Path,
    *,
    size: str = "paper",
    seed: int = 0,
    presets: Sequence[str] = tuple(VARIANTS),
    particles: int | None = None,
    say: Say | None = None,
    progress: bool = False,
) -> DemoResult:
    """Run the experiment into ``out_dir`` (see the module).

    size: a :data:`~coopslam.sim.params.SIZES` preset. presets: names of :data:`VARIANTS`. particles:
    overrides the presets' particle count.
    say: receives one line per step; progress: the simulation's and each mapping's progress on stderr
    (:mod:`coopslam.progress`)."""
    from .. import __version__, pipeline
    from ..config import preset
    from ..datasets.carmen import CarmenLog
    from ..evaluation.truth import read_truth
    from ..io.map_server import read_map
    from ..io.tum import read_tum
    from ..progress import start_progress
    from ..sim.run import simulate_henhouse
    from ..types import Trajectory
    from .report import comparison_text, save_figures, write_report

    unknown = [name for name in presets if name not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown demo run {unknown[0]!r} (choose from {', '.join(VARIANTS)})")
    tell = say or (lambda _msg: None)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{out}: cannot create: {err.strerror or err}") from err
    seconds: dict[str, float] = {}
    steps = len(presets) + 3

    t0 = time.perf_counter()
    tell(f"[1/{steps}] simulating the {size} hen house (seed {seed})")
    with start_progress("simulating", "scans", enabled=progress) as bar:
        sim = simulate_henhouse(SimulationParams.preset(size), out / "sim", seed, progress=bar)
    seconds["simulate"] = time.perf_counter() - t0
    truth = read_truth(sim.truth)
    groundtruth = read_tum(sim.groundtruth)
    tell(f"      {sim.n_scans} scans, {sim.distance:.0f} m of route in {seconds['simulate']:.0f} s")

    maps, trajectories, evaluations, runs, configs = {}, {}, {}, {}, {}
    for k, name in enumerate(presets, start=2):
        base, changes = VARIANTS[name]
        cfg = preset(base).updated({"input": {"no_return_free": NO_RETURN_FREE},
                                    "map": {"export_resolution": MAP_RESOLUTION, "export_l_free": MAP_FREE_LOGODDS},
                                    **changes})
        if particles is not None:
            cfg = cfg.updated({"filter": {"particles": particles}})
        extra = " and the back end" if cfg.backend.enabled else " without the back end" if base == "improved" else ""
        tell(f"[{k}/{steps}] mapping with preset {base}{extra} ({cfg.filter.particles} particles)")
        t = time.perf_counter()
        result = pipeline.run(sim.log, out / name, cfg, progress=progress)
        seconds[name] = time.perf_counter() - t
        # Measured as written: the map_server map anyone else would measure (coopslam eval henhouse).
        maps[name], trajectories[name] = read_map(out / name / "map.yaml"), result.trajectory
        ev = evaluate_henhouse(truth, maps[name], result.trajectory, groundtruth)
        evaluations[name] = ev
        r = result.report
        runs[name] = {
            "scans processed": str(r["scans_processed"]),
            "mapping time (s)": f"{seconds[name]:.0f}",
            "configuration": f"preset {base}, "
            + ", ".join(f"{k} {json.dumps(v)}" for k, v in _changes(cfg, preset(base))),
        }
        configs[name] = cfg.to_yaml()
        ate = f", ATE RMSE {ev.ate.rmse:.3f} m" if ev.ate is not None else ""
        tell(f"      {r['scans_processed']} scans processed in {seconds[name]:.0f} s{ate}")

    tell(f"[{steps - 1}/{steps}] measuring the maps and drawing the figures")
    odom = [s.odom for s in CarmenLog(sim.log)]
    odometry = Trajectory(groundtruth.stamps, np.array(odom)) if len(odom) == len(groundtruth) else None
    files = save_figures(out, truth, maps, evaluations, trajectories, groundtruth, odometry)
    files.update({f"{name}/{f}": out / name / f for name in presets for f in RUN_FILES})
    files["tables_md"] = out / "tables.md"
    files["tables_txt"] = out / "tables.txt"
    files["evaluation"] = out / "evaluation.json"
    try:
        files["tables_md"].write_text(comparison_text(truth, evaluations) + "\n", encoding="utf-8")
        files["tables_txt"].write_text(
            "\n".join(format_tables(ev, f"== {name} ==") for name, ev in evaluations.items()), encoding="utf-8"
        )
        files["evaluation"].write_text(
            json.dumps({name: ev.as_dict() for name, ev in evaluations.items()}, indent=1) + "\n", encoding="utf-8"
        )
    except OSError as err:
        raise OutputError(f"{out}: cannot write: {err.strerror or err}") from err

    tell(f"[{steps}/{steps}] writing the report")
    lengths = truth.lengths
    facts = {
        "house": (
            f"{lengths['house_length']:.2f} m long, {lengths['house_width']:.2f} m wide; "
            f"{truth.params['layout']['rows']} cage rows of {lengths['row_length']:.2f} m, "
            f"{lengths['aisle_width']:.2f} m between rows"
        ),
        "run": f"{sim.n_scans} scans over {sim.distance:.0f} m of route in {sim.duration:.0f} s (seed {seed})",
        "sensor": (
            f"Livox Mid-360 as a 2D scan: {truth.params['sensor']['angular_resolution_deg']}° steps, "
            f"{truth.params['sensor']['rate_hz']} Hz, {truth.params['sensor']['range_max']} m"
        ),
        "odometry": (
            f"scale error {truth.params['odometry']['scale_error']}, heading drift "
            f"{truth.params['odometry']['heading_drift_deg_per_m']}°/m"
        ),
        "measuring": "each length between the two map faces found along a line of the truth file (coopslam measure)",
        "command": _command(out, size, seed, presets, particles),
        "coopslam": f"version {__version__}",
    }
    files["report"] = out / "report.html"
    listed = [sim.log, sim.groundtruth, sim.truth, *files.values()]
    outputs = {p.relative_to(out).as_posix(): _describe(p.relative_to(out).as_posix()) for p in listed}
    write_report(files["report"], truth, evaluations, files, facts, runs, configs=configs, outputs=outputs)
    seconds["total"] = time.perf_counter() - t0
    tell(f"done in {seconds['total']:.0f} s: {files['report']}")
    return DemoResult(out, evaluations, files, seconds)
