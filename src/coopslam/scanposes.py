"""Every input scan's pose, from the poses of the processed scans.

The filter estimates poses at the processed scans only. Each scan in between is recorded relative to
the last processed scan before it (carried forward by odometry, or scan-matched against the best map:
``filter.fill``); once the processed poses are final (after any smoothing), each such scan is that
processed pose composed with its relative pose. With ``spread``, the gap between where the carried-
forward chain ends and where the next processed scan really is gets spread over the scans between, in
proportion to the distance travelled (the trajectory then has no jump at the processed scans). Scans
before the first processed one are carried backwards from it by odometry.
"""

from __future__ import annotations

import numpy as np

from .se2 import compose, relative, wrap_angle

__all__ = ["ScanPoses", "spread_gaps"]


class ScanPoses:
    """The per-scan records of a run, in input order (see the module docstring)."""

    def __init__(self) -> None:
        self.stamps: list[float] = []
        self.owner: list[int] = []  # index of the processed scan a scan's relative pose refers to (-1: none yet)
        self.rels: list[np.ndarray] = []  # the scan's pose relative to its owner's
        self.span_end: dict[int, np.ndarray] = {}  # per processed scan: its carried-forward pose from the last one
        self.first_odoms: list[np.ndarray] = []  # odometry of the scans before the first processed one

    def __len__(self) -> int:
        return len(self.stamps)

    def add(self, stamp: float, owner: int, rel: np.ndarray) -> None:
        self.stamps.append(float(stamp))
        self.owner.append(int(owner))
        self.rels.append(np.array(rel, dtype=np.float64))

    def poses(self, pose_of: dict[int, np.ndarray], first: int, spread: bool) -> np.ndarray:
        """Every scan's pose (n, 3), given ``pose_of[k]``, the final pose of each processed scan k, the
        index ``first`` of the first processed scan, and whether to spread the gaps."""
        own = np.asarray(self.owner)
        rels = np.asarray(self.rels).reshape(-1, 3)
        ok = own >= 0
        poses = np.empty((len(self.stamps), 3))
        poses[ok] = compose(np.array([pose_of[int(k)] for k in own[ok]]), rels[ok])
        if spread:
            spread_gaps(poses, own, rels, pose_of, self.span_end)
        if not ok.all():
            before = np.flatnonzero(~ok)
            if len(self.first_odoms) > before.size:
                o = np.asarray(self.first_odoms)
                poses[before] = compose(pose_of[first], relative(o[-1], o[: before.size]))
            else:
                poses[before] = pose_of[first]
        return poses


def spread_gaps(poses: np.ndarray, owner: np.ndarray, rels: np.ndarray, pose_of: dict, span_end: dict) -> None:
    """Fill smoothing, in place: between two processed scans a and b, the scans carried forward
    from a (by odometry or tracking) end at F_b = P_a + span_end[b] instead of P_b; each gets the fraction of the gap
    P_b - F_b (x, y and heading, world frame) that its distance travelled from a is of the whole span."""
    n = owner.shape[0]
    i = 0
    while i < n:
        a = int(owner[i])
        j = i
        while j < n and owner[j] == a:
            j += 1
        if a >= 0 and j < n and int(owner[j]) in span_end and i < j:
            b = int(owner[j])
            f_b = compose(pose_of[a], span_end[b])
            gap = np.asarray(pose_of[b]) - f_b
            gap[2] = wrap_angle(gap[2])
            chain = np.vstack((rels[i:j], span_end[b][None, :]))
            seg = np.hypot(*np.diff(np.vstack((np.zeros(3), chain))[:, :2], axis=0).T)
            total = seg.sum()
            frac = np.cumsum(seg)[:-1] / total if total > 1e-9 else np.linspace(0, 1, j - i + 2)[1:-1]
            for k in range(i + 1 if i == a else i, j):  # the processed scan a itself stays
                poses[k] = poses[k] + frac[k - i] * gap
                poses[k, 2] = wrap_angle(poses[k, 2])
        i = j
