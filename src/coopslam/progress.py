"""Progress of a long loop on stderr, with a percentage and an ETA when the total is known.

:func:`start_progress` picks the form. On a terminal: a tqdm bar. Elsewhere (a pipe, a CI log), plain
lines that a log keeps: one at every 10 % with the ETA, or, when the total is unknown, one every
:data:`PLAIN_INTERVAL` seconds with the count and the rate. Disabled: :data:`SILENT`, which does
nothing. Every form has the same methods, so a loop reports without asking whether anyone watches::

    with start_progress("mapping", "scans", total=len(scans), enabled=verbose) as bar:
        for scan in scans:
            ...
            bar.update()

:func:`compile_notice` says, once, when numba starts compiling a kernel it did not find in its cache
(a first run, or kernels changed since): the first run is otherwise silent for a minute.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

__all__ = ["Progress", "PlainProgress", "BarProgress", "SILENT", "start_progress", "compile_notice",
           "PLAIN_INTERVAL", "COMPILE_MESSAGE"]

PLAIN_INTERVAL = 30.0  # seconds between plain lines when the total is unknown
COMPILE_MESSAGE = "compiling kernels (first run only, cached afterwards)..."


class Progress:
    """The silent form, and the methods every form has."""

    def reset(self, total: int | None = None) -> None:
        """Start counting again from 0, towards ``total`` (None: unknown)."""

    def update(self, n: int = 1) -> None:
        """``n`` more units done."""

    def set_postfix(self, refresh: bool = True, **values) -> None:
        """Values shown after the count (``processed=12``); ``refresh``: show them now."""

    def close(self) -> None:
        """The loop is over: finish the bar or write the last line."""

    def abandon(self) -> None:
        """The loop failed: stop without a summary (the error says what happened)."""
        self.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abandon()


SILENT = Progress()


def _clock(seconds: float) -> str:
    """``mm:ss``, or ``h:mm:ss`` from an hour on."""
    s = int(round(max(seconds, 0.0)))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class PlainProgress(Progress):
    """Whole lines on ``stream``: at every 10 % with the ETA when the total is known, otherwise every
    ``interval`` seconds with the rate; a last line at :meth:`close` unless the 100 % line said it all."""

    def __init__(self, desc: str, unit: str, total: int | None = None, stream: TextIO | None = None,
                 interval: float = PLAIN_INTERVAL, clock: Callable[[], float] = time.monotonic) -> None:
        self.desc, self.unit = desc, unit
        self.stream = stream if stream is not None else sys.stderr
        self.interval = float(interval)
        self.clock = clock
        self.postfix = ""
        self.reset(total)

    def reset(self, total: int | None = None) -> None:
        self.total = None if total is None else int(total)
        self.done = 0
        self.t0 = self.last_time = self.clock()
        self.last_step = 0  # tenths of the total already reported
        self.said_last = False

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.total:
            step = min(10 * self.done // self.total, 10)
            if step > self.last_step:
                self.last_step = step
                self._line(final=self.done >= self.total)
        elif self.clock() - self.last_time >= self.interval:
            self._line(final=False)

    def set_postfix(self, refresh: bool = True, **values) -> None:
        self.postfix = "".join(f", {k}={v}" for k, v in values.items())

    def close(self) -> None:
        if self.done and not self.said_last:
            self._line(final=True)

    def abandon(self) -> None:
        self.said_last = True

    def _line(self, final: bool) -> None:
        now = self.clock()
        self.last_time = now
        elapsed = now - self.t0
        if self.total:
            pct = 100 * self.done // self.total
            text = f"{self.desc}: {pct:3d}% ({self.done}/{self.total} {self.unit})"
        else:
            text = f"{self.desc}: {self.done} {self.unit}"
        if final:
            text += f" in {_clock(elapsed)}"
            self.said_last = True
        elif self.total:
            eta = elapsed * (self.total - self.done) / self.done
            text += f", {_clock(elapsed)} elapsed, ETA {_clock(eta)}"
        else:
            text += f", {_clock(elapsed)} elapsed, {self.done / elapsed if elapsed > 0 else 0.0:.1f} {self.unit}/s"
        self.stream.write(text + self.postfix + "\n")
        self.stream.flush()


class BarProgress(Progress):
    """A tqdm bar on a terminal: count, rate, and with a total the percentage and the ETA."""

    def __init__(self, desc: str, unit: str, total: int | None = None, stream: TextIO | None = None) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, unit=f" {unit}", file=stream if stream is not None else sys.stderr,
                        dynamic_ncols=True, mininterval=0.5)

    def reset(self, total: int | None = None) -> None:
        self.bar.reset(total=total)

    def update(self, n: int = 1) -> None:
        self.bar.update(n)

    def set_postfix(self, refresh: bool = True, **values) -> None:
        self.bar.set_postfix(refresh=refresh, **values)

    def close(self) -> None:
        self.bar.close()


def start_progress(desc: str, unit: str, total: int | None = None, *, enabled: bool = True,
                   stream: TextIO | None = None) -> Progress:
    """The progress form for ``stream`` (default stderr): a bar on a terminal, plain lines elsewhere,
    :data:`SILENT` when not ``enabled``. ``desc`` names the loop ("mapping"), ``unit`` what it counts."""
    if not enabled:
        return SILENT
    stream = stream if stream is not None else sys.stderr
    if stream.isatty():
        return BarProgress(desc, unit, total, stream)
    return PlainProgress(desc, unit, total, stream)


@contextmanager
def compile_notice(*, enabled: bool = True, stream: TextIO | None = None,
                   clock: Callable[[], float] = time.monotonic) -> Iterator[None]:
    """Within the block, write :data:`COMPILE_MESSAGE` to ``stream`` (default stderr) when numba starts
    its first compilation, and the seconds it took when the block ends; nothing when every kernel the
    block calls comes from numba's cache. Listens to numba's ``numba:compile`` event, which numba
    raises only for a signature it did not load from the cache."""
    if not enabled:
        yield
        return
    from numba.core import event

    out = stream if stream is not None else sys.stderr
    started: list[float] = []

    class _Notice(event.Listener):
        def on_start(self, ev) -> None:
            if not started:
                started.append(clock())
                out.write(COMPILE_MESSAGE + "\n")
                out.flush()

        def on_end(self, ev) -> None:
            pass

    with event.install_listener("numba:compile", _Notice()):
        yield
    if started:
        out.write(f"kernels compiled in {_clock(clock() - started[0])}\n")
        out.flush()
