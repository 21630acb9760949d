"""A run's files are written all or none: a failed write (a full disk), an interrupt while writing, or a
failure in the bag leaves the files of an earlier run in the same folder byte for byte as they were."""

from __future__ import annotations

import builtins
import errno
import io
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from coopslam.config import preset
from coopslam.errors import OutputError
from coopslam.io import outputs
from coopslam.io.outputs import StagedFiles, write_outputs
from coopslam.mapper import MappingResult
from coopslam.mapping.image import MapImage
from coopslam.signals import signals_deferred
from coopslam.types import Trajectory

NAMES = {"map.pgm", "map.yaml", "map.png", "trajectory.tum", "config.yaml", "report.json"}


def result(shift: float = 0.0, cells: int = 120) -> MappingResult:
    """A finished run without mapping: a map with a wall, a straight trajectory (``shift`` tells runs apart)."""
    occ = np.full((cells, cells), 0.1)
    occ[:, cells // 2] = 0.9
    occ[:10, :10] = np.nan
    n = 50
    poses = np.column_stack((np.linspace(0.5, 2.0, n) + shift, np.full(n, 1.0), np.zeros(n)))
    traj = Trajectory(np.arange(n) * 0.1, poses)
    return MappingResult(map=MapImage(occ, 0.05, (0.0, 0.0, 0.0)), trajectory=traj, processed=traj,
                         report={"scans_read": n, "shift": shift}, config=preset("gmapping"), odometry=poses)


def snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture
def earlier(tmp_path):
    """A folder holding a finished run's files, and their bytes."""
    out = tmp_path / "out"
    write_outputs(result(), out, bag_out=out / "run.mcap")
    return out, snapshot(out)


def test_every_file_written_and_replaced_whole(earlier):
    out, before = earlier
    assert set(before) == NAMES | {"run.mcap"}
    assert b"image: map.pgm" in before["map.yaml"]  # the final name, not the temporary's
    write_outputs(result(shift=1.0), out, bag_out=out / "run.mcap")
    after = snapshot(out)
    assert set(after) == set(before)  # no temporaries left
    assert all(after[n] != before[n] for n in ("trajectory.tum", "report.json", "map.png", "run.mcap"))


class FullDisk:
    """``open`` for writing whose files take ``budget`` bytes in all, then fail as a full disk does:
    the injected failure of the low-level write (a real full disk needs a file system to fill)."""

    def __init__(self, budget: int) -> None:
        self.budget = budget
        self.real_open = builtins.open

    def __call__(self, file, mode="r", *args, **kwargs):
        f = self.real_open(file, mode, *args, **kwargs)
        return f if "r" in mode and "+" not in mode else _Filling(f, self)


class _Filling:
    def __init__(self, f, disk: FullDisk) -> None:
        self._f, self._disk = f, disk

    def write(self, data):
        size = len(data.encode() if isinstance(data, str) else data)
        if size > self._disk.budget:
            self._f.write(data[: self._disk.budget])  # what fitted, as a real disk leaves it
            self._disk.budget = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._disk.budget -= size
        return self._f.write(data)

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __iter__(self):
        return iter(self._f)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


@pytest.mark.parametrize("budget", [0, 3000, 20000, 60000])  # the disk fills in the first, or a later, file
def test_a_full_disk_leaves_the_earlier_run_as_it_was(earlier, monkeypatch, budget):
    out, before = earlier
    disk = FullDisk(budget)
    monkeypatch.setattr(builtins, "open", disk)
    monkeypatch.setattr(io, "open", disk)
    with pytest.raises(OutputError, match="No space left on device") as err:
        write_outputs(result(shift=1.0), out, bag_out=out / "run.mcap")
    monkeypatch.undo()
    assert str(out) in str(err.value)
    assert snapshot(out) == before


def test_an_interrupt_while_writing_leaves_the_earlier_run(earlier, monkeypatch):
    out, before = earlier
    real = outputs.write_pgm

    def interrupted(path, *args):
        real(path, *args)
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "write_pgm", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_outputs(result(shift=1.0), out, bag_out=out / "run.mcap")
    assert snapshot(out) == before


def test_a_failed_bag_leaves_the_earlier_run(earlier, monkeypatch):
    out, before = earlier
    from coopslam.io import mcap

    def broken(path, *args, **kwargs):
        path.write_bytes(b"half a bag")
        raise OutputError(f"{path}: cannot write bag: No space left on device")

    monkeypatch.setattr(mcap, "write_bag_out", broken)
    with pytest.raises(OutputError, match=r"run\.mcap: cannot write: .*No space left on device"):
        write_outputs(result(shift=1.0), out, bag_out=out / "run.mcap")
    assert snapshot(out) == before


def test_staged_files_discard_without_commit(tmp_path):
    with StagedFiles() as staged:
        staged.path(tmp_path / "a.txt").write_text("a")
        staged.path(tmp_path / "b.txt").write_text("b")
    assert list(tmp_path.iterdir()) == []
    with StagedFiles() as staged:
        staged.path(tmp_path / "a.txt").write_text("a")
        staged.commit()
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


@pytest.mark.skipif(sys.platform == "win32", reason="needs RLIMIT_FSIZE")
def test_a_write_the_kernel_refuses_leaves_the_earlier_run(earlier):
    """A real failure of the write system call in a child process: a file size limit (RLIMIT_FSIZE) makes
    the kernel refuse the write past it (EFBIG), as a full disk refuses it (ENOSPC)."""
    out, before = earlier
    code = textwrap.dedent(f"""
        import resource, signal, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from test_outputs import result
        from coopslam.errors import OutputError
        from coopslam.io.outputs import write_outputs
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead of a signal
        resource.setrlimit(resource.RLIMIT_FSIZE, (8000, 8000))  # map.pgm (14 kB) does not fit
        try:
            write_outputs(result(shift=1.0), {str(out)!r}, bag_out={str(out / "run.mcap")!r})
        except OutputError as err:
            print(err)
            sys.exit(2)
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "File too large" in p.stdout and "map.pgm" in p.stdout, p.stdout
    assert snapshot(out) == before


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_signal_waits_for_the_renames_to_end():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            signal.raise_signal(signal.SIGINT)
            done.append("the block went on")
    assert done == ["the block went on"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_map_png_draws_the_kept_loops_in_green(tmp_path):
    from dataclasses import replace

    from PIL import Image

    def green(r):
        outputs.draw_png(tmp_path / "map.png", r)
        rgb = np.asarray(Image.open(tmp_path / "map.png").convert("RGB")).astype(int)
        return int(((rgb[..., 1] > 150) & (rgb[..., 0] < 60)).sum())

    r = result()
    assert green(r) == 0
    assert green(replace(r, loops=np.array([[0, 49]], dtype=np.int64))) > 20
