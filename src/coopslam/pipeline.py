"""The batch run: read a log, feed every scan to a :class:`~coopslam.mapper.Mapper`, write the outputs.

Outputs of :func:`write_outputs`: ``map.pgm`` + ``map.yaml`` (map_server), ``map.png`` (map with the
trajectory), ``trajectory.tum`` (one pose per input scan), ``config.yaml``, ``report.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from .config import Config
from .datasets.base import Dataset, open_dataset
from .datasets.options import DatasetOptions
from .errors import OutputError
from .io.map_server import map_pixels, write_map
from .io.tum import write_tum
from .mapper import Mapper, MappingResult
from .progress import compile_notice, start_progress

__all__ = ["MappingResult", "build_map", "run", "write_outputs", "dataset_options", "example_log"]


def example_log() -> Path:
    """The small example log bundled with the package (a simulated hen-house aisle)."""
    return Path(__file__).parent / "data" / "example" / "henhouse.clf.gz"


def dataset_options(config: Config, **extra) -> DatasetOptions:
    return DatasetOptions(flaser_fov_steps=config.input.flaser_fov_steps, max_range=config.input.max_range, **extra)


def build_map(dataset: Dataset, config: Config, progress: bool = False, keep_scans: bool = False) -> MappingResult:
    """Map every scan of ``dataset``. Raises InputError for data it cannot use (no scans, no odometry).
    ``keep_scans``: the result also holds the processed scans (``MappingResult.scans``)."""
    with compile_notice(enabled=progress):  # the mapper compiles its kernels first (a minute, once)
        mapper = Mapper(config, name=str(dataset.name), keep_scans=keep_scans)
    total = getattr(dataset, "expected_scans", None)
    with start_progress("mapping", "scans", total=total, enabled=progress) as bar:
        for scan in dataset:
            mapper.add_scan(scan)
            bar.update()
    return mapper.finish(dataset.stats)


def _check_writable(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".coopslam-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise OutputError(f"{out_dir}: cannot write output folder: {err.strerror or err}") from err


def _draw_png(path: Path, result: MappingResult) -> None:
    from PIL import Image, ImageDraw

    mc = result.config.map
    img = map_pixels(result.map, mc.export_occupied, mc.export_free)
    h, w = img.shape
    scale = max(1, min(4, 2000 // max(h, w, 1)))
    rgb = Image.fromarray(img).convert("RGB").resize((w * scale, h * scale), Image.NEAREST)
    ox, oy, _ = result.map.origin
    res = result.map.resolution
    xy = result.trajectory.poses[:, :2]
    px = (xy[:, 0] - ox) / res * scale
    py = (h - (xy[:, 1] - oy) / res) * scale
    draw = ImageDraw.Draw(rgb)
    if len(px) > 1:
        draw.line(list(zip(px.tolist(), py.tolist())), fill=(220, 30, 30), width=max(1, scale // 2))
    rgb.save(path)


def write_outputs(result: MappingResult, out_dir: str | Path) -> dict[str, Path]:
    """Write every output file of a finished run into ``out_dir``."""
    out_dir = Path(out_dir)
    _check_writable(out_dir)
    mc = result.config.map
    try:
        pgm, yml = write_map(out_dir / "map", result.map, mc.export_occupied, mc.export_free)
        write_tum(out_dir / "trajectory.tum", result.trajectory)
        _draw_png(out_dir / "map.png", result)
        (out_dir / "config.yaml").write_text(result.config.to_yaml())
        (out_dir / "report.json").write_text(json.dumps(result.report, indent=2) + "\n")
    except OSError as err:
        raise OutputError(f"{out_dir}: cannot write outputs: {err.strerror or err}") from err
    return {"pgm": pgm, "yaml": yml, "trajectory": out_dir / "trajectory.tum", "png": out_dir / "map.png",
            "config": out_dir / "config.yaml", "report": out_dir / "report.json"}


def run(input_path: str | Path, out_dir: str | Path | None, config: Config, progress: bool = False,
        dataset: Dataset | None = None, options: DatasetOptions | None = None,
        bag_out: str | Path | None = None, bag_scans: bool = False) -> MappingResult:
    """Map ``input_path`` with ``config``; write the outputs to ``out_dir`` (and a ROS 2 bag to ``bag_out``,
    with the scans on ``/scan`` when ``bag_scans``: :func:`~coopslam.io.mcap.write_run_bag`) only on success."""
    if out_dir is not None:
        _check_writable(Path(out_dir))
    if bag_out is not None:
        _check_writable(Path(bag_out).parent)
    ds = dataset or open_dataset(input_path, options or dataset_options(config))
    result = build_map(ds, config, progress=progress)
    if out_dir is not None:
        write_outputs(result, out_dir)
    if bag_out is not None:
        from .io.mcap import write_run_bag

        try:
            write_run_bag(bag_out, result, ds, scans=bag_scans)
        except OSError as err:
            raise OutputError(f"{bag_out}: cannot write bag: {err.strerror or err}") from err
    return result
