"""The back end on a thread beside the filter: its work overlaps the filter's, its answers stay the same.

The back end's nodes are added on another thread while the filter goes on to the next scans: one
worker thread for the whole process takes the nodes in the order given. Every numba kernel releases
the GIL (``nogil``), so the two run at once where a core is free.
The poses the back end ends with are those of :class:`~.backend.Backend` fed on the caller's thread:
it gets the same nodes in the same order, and nothing it does depends on when.

What does depend on when is what the caller reads while mapping: the live pose (:meth:`correct`) and
the solution the filter may go on from (:meth:`solved_chain`). To keep them deterministic too, both
are the back end's as it stood ``lag`` nodes back: :meth:`add_node` waits until that node is in, and
they are never a later one's, however far the worker has got.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from ..config import Config
from ..se2 import compose, relative
from .backend import Backend, BackendResult

__all__ = ["BackgroundBackend", "LAG_NODES"]

# the live pose is corrected by the back end as of this many nodes back: room for a solution or a
# submap's drawing (a tenth of a second or more) before the filter has to wait for it
LAG_NODES = 2

_executor: ThreadPoolExecutor | None = None
_executor_lock = threading.Lock()


def _worker() -> ThreadPoolExecutor:
    """The process's one back-end thread (first in, first out: each back end's nodes run in order).
    Shared, so that a mapper dropped before its end leaves no thread behind."""
    global _executor
    with _executor_lock:
        if _executor is None:
            _executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="coopslam-backend")
        return _executor


class BackgroundBackend:
    """A :class:`~.backend.Backend` whose nodes are added on the back-end thread (module docstring).
    ``lag``: the live pose's correction is that of ``lag`` nodes back (0: the caller waits for every
    node, as with the plain back end)."""

    def __init__(self, config: Config, lag: int = LAG_NODES):
        if lag < 0:
            raise ValueError("lag must be 0 or more")
        self.backend = Backend(config)
        self.lag = lag
        self.busy_seconds = 0.0  # the worker's seconds adding nodes
        self._pending: deque[Future] = deque()  # nodes handed to the worker and not yet waited for
        self._chain = np.zeros((0, 3))  # the chain given with the last node
        self._anchor: tuple[int, np.ndarray] | None = None  # (j, solution): the last solution then, j its last node
        self._taken: np.ndarray | None = None  # the solution :meth:`solved_chain` last gave

    def add_node(self, scan: tuple, chain: np.ndarray) -> None:
        """As :meth:`.Backend.add_node`; returns once the node ``lag`` back is in. Raises what the
        worker raised."""
        self._chain = np.array(chain, dtype=np.float64).reshape(-1, 3)  # the worker reads its own copy later
        self._pending.append(_worker().submit(self._add, scan, self._chain))
        while len(self._pending) > self.lag:
            self._anchor = self._pending.popleft().result()

    def correct(self, pose: np.ndarray) -> np.ndarray:
        """A pose in the frame of the filter's current trajectory, moved by the correction the back end
        had ``lag`` nodes back: that solution's last node, carried on by the filter's current chain."""
        if self._anchor is None:
            return np.asarray(pose, dtype=np.float64)
        j, solution = self._anchor
        return compose(solution[j], relative(self._chain[j], pose))

    def solved_chain(self, chain: np.ndarray) -> np.ndarray | None:
        """The filter's ``chain`` (n, 3) as the back end had solved it ``lag`` nodes back (its nodes up to
        that solution's last, the later ones carried on by the chain's steps); None where there is no
        solution, or it is the one this gave last. The live pose is then corrected from this chain."""
        if self._anchor is None or self._anchor[1] is self._taken:
            return None
        j, solution = self._anchor
        chain = np.asarray(chain, dtype=np.float64).reshape(-1, 3)
        out = np.vstack((solution[:j + 1], compose(solution[j], relative(chain[j], chain[j + 1:])).reshape(-1, 3)))
        self._taken = solution
        return out

    def moved_to(self, chain: np.ndarray) -> None:
        """The filter went on from ``chain`` (:meth:`solved_chain`'s): the live pose's frame is now that."""
        self._chain = np.array(chain, dtype=np.float64).reshape(-1, 3)

    def finish(self, chain: np.ndarray) -> BackendResult:
        """Every node in, then :meth:`.Backend.finish`."""
        while self._pending:
            self._pending.popleft().result()
        return self.backend.finish(chain)

    def _add(self, scan: tuple, chain: np.ndarray) -> tuple[int, np.ndarray] | None:
        t0 = time.perf_counter()
        be = self.backend
        be.add_node(scan, chain)
        last = len(be.solution) - 1
        self.busy_seconds += time.perf_counter() - t0
        # a solution is never changed in place, only replaced: the filter's thread may read this one
        return None if last < 0 else (last, be.solution)
