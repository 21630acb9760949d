"""A finished run's files, written so that a folder never holds half a run.

:func:`write_outputs` writes ``map.pgm`` + ``map.yaml`` (map_server), ``map.png`` (the map with the
trajectory), ``trajectory.tum`` (one pose per input scan), ``config.yaml``, ``report.json`` and, when
asked, the run as a ROS 2 bag. Every file is first written under a temporary name in its own folder
(:class:`StagedFiles`); only once all of them are complete are they renamed into place, ``map.pgm``
before ``map.yaml`` (a reader that finds the new YAML finds its image). A failure or an interrupt before
that removes the temporaries: the files of an earlier run in the same folder stay byte for byte as
they were. A rename within one folder needs no space for the data, so a full disk shows while writing.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
from pathlib import Path

from ..errors import OutputError
from ..signals import signals_deferred
from .map_server import map_pixels, write_map_yaml, write_pgm
from .tum import write_tum

__all__ = ["StagedFiles", "check_writable", "check_bag_out", "write_outputs", "draw_png"]


class StagedFiles:
    """Files written under temporary names beside their final ones, then renamed into place together.

    ``path(final)`` gives the temporary to write ``final`` to (a hidden name in the same folder,
    keeping the suffix: some writers choose the format by it); :meth:`commit` renames every one into
    place in the order they were asked for; :meth:`discard` removes them. As a context manager it
    discards on any exception (KeyboardInterrupt included) and on leaving without a commit."""

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []  # (temporary, final)
        self._committed = False

    def path(self, final: str | Path) -> Path:
        final = Path(final)
        tmp = final.with_name(f".{final.name}.{secrets.token_hex(4)}.tmp{final.suffix}")
        self._staged.append((tmp, final))
        return tmp

    def commit(self) -> None:
        with signals_deferred():
            for tmp, _ in self._staged:
                if tmp.is_file():
                    _fsync(tmp)
            for tmp, final in self._staged:
                os.replace(tmp, final)
            for folder in {final.parent for _, final in self._staged}:
                _fsync_folder(folder)
            self._committed = True

    def discard(self) -> None:
        with signals_deferred():
            for tmp, _ in self._staged:
                if tmp.is_dir() and not tmp.is_symlink():
                    shutil.rmtree(tmp, ignore_errors=True)
                else:
                    tmp.unlink(missing_ok=True)

    def __enter__(self) -> StagedFiles:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if not self._committed:
            self.discard()


def _fsync(path: Path) -> None:
    """The file's data on the disk before its name replaces the old one (else a crash can leave the
    new name on an empty file)."""
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform without folder handles (Windows): its renames are durable anyway
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def check_writable(out_dir: str | Path) -> None:
    """Create ``out_dir`` and make sure a file can be created in it (before a run, not after)."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".coopslam-write-test-{secrets.token_hex(4)}"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise OutputError(f"{out_dir}: cannot write output folder: {err.strerror or err}") from err


def check_bag_out(path: str | Path) -> None:
    """The ``--bag-out`` location: its folder writable; a bag folder (a name not ending in ``.mcap``)
    must not exist yet (a single ``.mcap`` file is replaced)."""
    path = Path(path)
    if path.suffix.lower() != ".mcap" and path.exists():
        raise OutputError(f"{path}: exists already; remove it or choose another --bag-out")
    check_writable(path.parent)


def draw_png(path: str | Path, result) -> None:
    """``map.png``: the exported map with the trajectory in red and the loop closures the back end kept
    in green, each a line between its two scans (at most 4x, about 2000 pixels)."""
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
    for a, b in ([] if result.loops is None else result.loops.tolist()):
        draw.line([(px[a], py[a]), (px[b], py[b])], fill=(20, 170, 60), width=max(1, scale // 2))
    rgb.save(path)


def _reason(err: BaseException, tmp: Path, final: Path) -> str:
    """The OS's words for a failed write of ``final`` (written as ``tmp``): a writer's OutputError
    carries the OSError as its cause, or says it in its message."""
    cause = err.__cause__ if isinstance(err, OutputError) and isinstance(err.__cause__, OSError) else err
    if isinstance(cause, OSError) and cause.strerror:
        return cause.strerror
    text = str(cause).replace(str(tmp), str(final))
    return text[len(str(final)) + 2:] if text.startswith(f"{final}: ") else text


def write_outputs(result, out_dir: str | Path | None, bag_out: str | Path | None = None, *,
                  dataset=None, bag_scans: bool = False) -> dict[str, Path]:
    """Write every output file of a finished run (a :class:`~coopslam.mapper.MappingResult`) into
    ``out_dir`` (None: none), and the run as a ROS 2 bag to ``bag_out`` when given (its frames, laser
    mount and, with ``bag_scans``, scans from ``dataset``: :func:`~coopslam.io.mcap.write_run_bag`):
    all of them, or none (see the module). Returns the paths written by name. OutputError names the
    file that could not be written."""
    paths: dict[str, Path] = {}
    writers = {}
    if out_dir is not None:
        out_dir = Path(out_dir)
        check_writable(out_dir)
        mc = result.config.map
        paths = {"trajectory": out_dir / "trajectory.tum", "png": out_dir / "map.png",
                 "config": out_dir / "config.yaml", "report": out_dir / "report.json",
                 "pgm": out_dir / "map.pgm", "yaml": out_dir / "map.yaml"}
        writers = {
            "trajectory": lambda p: write_tum(p, result.trajectory),
            "png": lambda p: draw_png(p, result),
            "config": lambda p: p.write_text(result.config.to_yaml()),
            "report": lambda p: p.write_text(json.dumps(result.report, indent=2) + "\n"),
            "pgm": lambda p: write_pgm(p, result.map, mc.export_occupied, mc.export_free),
            "yaml": lambda p: write_map_yaml(p, result.map, paths["pgm"].name),
        }
    if bag_out is not None:
        from .mcap import write_run_bag

        check_bag_out(bag_out)
        paths["bag"] = Path(bag_out)
        writers["bag"] = lambda p: write_run_bag(p, result, dataset, scans=bag_scans)
    with StagedFiles() as staged:
        for name, final in paths.items():
            tmp = staged.path(final)
            try:
                writers[name](tmp)
            except (OSError, OutputError) as err:
                raise OutputError(f"{final}: cannot write: {_reason(err, tmp, final)}") from err
        try:
            staged.commit()
        except OSError as err:
            raise OutputError(f"{err.filename}: cannot put in place: {err.strerror or err}") from err
    return paths
