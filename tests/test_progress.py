"""The progress forms: plain lines with the ETA off a terminal, a bar on one, nothing when disabled."""

from __future__ import annotations

import io

from coopslam.progress import SILENT, BarProgress, PlainProgress, start_progress


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_every_tenth_with_the_eta():
    out, clock = io.StringIO(), Clock()
    p = PlainProgress("mapping", "scans", total=200, stream=out, clock=clock)
    for _ in range(200):
        clock.t += 0.5
        p.update()
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0] == "mapping:  10% (20/200 scans), 00:10 elapsed, ETA 01:30"
    assert lines[4] == "mapping:  50% (100/200 scans), 00:50 elapsed, ETA 00:50"
    assert lines[-1] == "mapping: 100% (200/200 scans) in 01:40"


def test_plain_lines_without_a_total_give_the_rate_at_intervals():
    out, clock = io.StringIO(), Clock()
    p = PlainProgress("mapping", "scans", stream=out, interval=30.0, clock=clock)
    for _ in range(100):
        clock.t += 1.0
        p.update()
    p.set_postfix(processed=7)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "mapping: 30 scans, 00:30 elapsed, 1.0 scans/s"
    assert len(lines) == 4  # at 30, 60 and 90 s, and the last one
    assert lines[-1] == "mapping: 100 scans in 01:40, processed=7"


def test_reset_sets_the_total_and_restarts_the_clock():
    out, clock = io.StringIO(), Clock()
    p = PlainProgress("simulating", "frames", stream=out, clock=clock)
    clock.t = 100.0
    p.reset(total=4)
    for _ in range(4):
        clock.t += 3600.0
        p.update()
    assert out.getvalue().splitlines()[1] == "simulating:  50% (2/4 frames), 2:00:00 elapsed, ETA 2:00:00"
    assert out.getvalue().splitlines()[-1] == "simulating: 100% (4/4 frames) in 4:00:00"


def test_close_writes_nothing_when_nothing_was_done():
    out = io.StringIO()
    PlainProgress("mapping", "scans", total=10, stream=out).close()
    assert out.getvalue() == ""


def test_the_form_follows_the_stream():
    assert start_progress("mapping", "scans", enabled=False) is SILENT
    assert isinstance(start_progress("mapping", "scans", stream=io.StringIO()), PlainProgress)
    term = Terminal()
    with start_progress("mapping", "scans", total=3, stream=term) as bar:
        assert isinstance(bar, BarProgress)
        bar.update(3)
    assert "3/3" in term.getvalue() and "100%" in term.getvalue()


def test_silent_takes_every_call():
    with SILENT as bar:
        bar.reset(5)
        bar.update(2)
        bar.set_postfix(processed=1, refresh=False)


def test_a_failed_loop_ends_without_a_summary_line():
    out = io.StringIO()
    try:
        with PlainProgress("mapping", "scans", total=None, stream=out) as bar:
            bar.update(5)
            raise ValueError("bad line")
    except ValueError:
        pass
    assert out.getvalue() == ""  # the error message is the only line the user sees
    with PlainProgress("mapping", "scans", total=None, stream=out) as bar:
        bar.update(5)
    assert out.getvalue().startswith("mapping: 5 scans in")


KERNEL = '''
from numba import njit


@njit(cache=True)
def twice(x):
    return 2 * x
'''


def _load(path, name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_compile_notice_speaks_only_when_numba_compiles(tmp_path):
    from coopslam.progress import COMPILE_MESSAGE, compile_notice

    src = tmp_path / "kernel_for_notice.py"
    src.write_text(KERNEL)
    out = io.StringIO()
    with compile_notice(stream=out):
        assert _load(src, "kernel_for_notice_a").twice(2) == 4  # not in the cache yet: compiled
    assert out.getvalue().splitlines()[0] == COMPILE_MESSAGE
    assert out.getvalue().splitlines()[1].startswith("kernels compiled in ")
    out = io.StringIO()
    with compile_notice(stream=out):
        assert _load(src, "kernel_for_notice_b").twice(3) == 6  # a new dispatcher, loaded from the cache
    assert out.getvalue() == ""
    out = io.StringIO()
    with compile_notice(stream=out, enabled=False):
        assert _load(src, "kernel_for_notice_c").twice(2.5) == 5.0  # a new signature, but not asked to tell
    assert out.getvalue() == ""
