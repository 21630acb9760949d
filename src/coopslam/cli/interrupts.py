"""Ctrl-C and SIGTERM at the command line: one line, ``coopslam <command>: interrupted``, and exit code
128 + the signal's number (130 for SIGINT, 143 for SIGTERM), wherever the signal lands.

Python runs a signal handler between two bytecodes of the main thread. When those are inside a call
back from compiled code (numba's nopython code calls ``_numba_unpickle`` and the like), the
KeyboardInterrupt the handler raises cannot travel back through the compiled frames: numba reports it
as ``SystemError: CPUDispatcher(...) returned a result with an exception set`` (the interrupt as its
cause), and a library may wrap such an error once more. Raising is still what stops every other
phase at once (compiling, reading, drawing), and a handler that only set a flag would leave those
running on. So the handler does both: it records the signal, then raises; and :func:`interrupted_by`
takes *any* exception that ends the command after a recorded signal as that signal's work, whatever
its type, and an exception with a KeyboardInterrupt anywhere in its chain of causes as an interrupt
(a KeyboardInterrupt raised without the handler, as in tests that call ``main`` in process).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["Interrupted", "SignalLog", "signals_handled", "interrupted_by"]

HANDLED = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """What the handler raises: a KeyboardInterrupt to every ``except`` (SIGTERM too). Its own class,
    because CPython marks a bare KeyboardInterrupt that ends any code it runs through ``PyRun_*`` (some
    extension modules' imports) and then ends the process by SIGINT, whatever the exit code asked."""


class SignalLog:
    """The first signal received while the command ran (None: none)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._settled = False

    def handler(self, signum: int, frame) -> None:
        if self._settled:
            return
        if self.signum is None:
            self.signum = signum
        raise Interrupted(signum)

    def settle(self) -> None:
        """The command has ended: a signal from now on changes nothing (its outcome is being told)."""
        self._settled = True


@contextmanager
def signals_handled() -> Iterator[SignalLog]:
    """SIGINT and SIGTERM raise KeyboardInterrupt (and are logged) inside the block. A signal the
    process was started ignoring stays ignored (``nohup``, a shell's background job)."""
    log = SignalLog()
    previous = {}
    for s in HANDLED:
        try:
            if signal.getsignal(s) is signal.SIG_IGN:
                continue
            previous[s] = signal.signal(s, log.handler)
        except ValueError:  # not the main thread (an embedding application): leave its handlers alone
            pass
    try:
        yield log
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def interrupted_by(err: BaseException | None, log: SignalLog) -> int | None:
    """The signal that ended the command (see the module), or None when ``err`` is an error of its own."""
    if log.signum is not None:
        return log.signum
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return int(signal.SIGINT)
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None
