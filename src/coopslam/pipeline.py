"""The batch run: read a log, feed every scan to a :class:`~coopslam.mapper.Mapper`, write the outputs
(:func:`coopslam.io.outputs.write_outputs`: all of them or none).
"""

from __future__ import annotations

from pathlib import Path

from .config import Config
from .datasets.base import Dataset, open_dataset
from .datasets.options import DatasetOptions
from .errors import ResourceError
from .io.outputs import check_bag_out, check_writable, write_outputs
from .mapper import Mapper, MappingResult
from .progress import compile_notice, start_progress

__all__ = ["MappingResult", "build_map", "run", "dataset_options", "example_log"]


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
            try:
                mapper.add_scan(scan)
            except ResourceError as err:  # which scan asked for it: a corrupted line is found so
                raise ResourceError(f"{scan.source or dataset.name}: {err}") from err
            bar.update()
    return mapper.finish(dataset.stats)


def run(input_path: str | Path, out_dir: str | Path | None, config: Config, progress: bool = False,
        dataset: Dataset | None = None, options: DatasetOptions | None = None,
        bag_out: str | Path | None = None, bag_scans: bool = False) -> MappingResult:
    """Map ``input_path`` with ``config``; write the outputs to ``out_dir`` (and a ROS 2 bag to ``bag_out``,
    with the scans on ``/scan`` when ``bag_scans``: :func:`~coopslam.io.mcap.write_run_bag`) only on success."""
    if out_dir is not None:
        check_writable(out_dir)
    if bag_out is not None:
        check_bag_out(bag_out)
    ds = dataset or open_dataset(input_path, options or dataset_options(config))
    result = build_map(ds, config, progress=progress)
    if out_dir is not None or bag_out is not None:
        write_outputs(result, out_dir, bag_out=bag_out, dataset=ds, bag_scans=bag_scans)
    return result
