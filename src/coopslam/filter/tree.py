"""GMapping's trajectory tree: each particle points at its newest node; nodes point at their parent, so
particles that share history share nodes and resampling copies no trajectory."""

from __future__ import annotations

import numpy as np

__all__ = ["TrajectoryNode", "chain"]


class TrajectoryNode:
    """One pose of a particle at a processed scan. index: the processed scan's index in the input."""

    __slots__ = ("pose", "index", "parent")

    def __init__(self, pose: np.ndarray, index: int, parent: "TrajectoryNode | None") -> None:
        self.pose = pose
        self.index = index
        self.parent = parent


def chain(node: TrajectoryNode | None) -> tuple[np.ndarray, np.ndarray]:
    """The path from the root to ``node``: scan indices int64 (n,) and poses float64 (n, 3), oldest first."""
    idx: list[int] = []
    poses: list[np.ndarray] = []
    while node is not None:
        idx.append(node.index)
        poses.append(node.pose)
        node = node.parent
    if not idx:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    return np.array(idx[::-1], dtype=np.int64), np.array(poses[::-1], dtype=np.float64)
