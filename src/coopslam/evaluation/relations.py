"""The relations metric of the Freiburg SLAM benchmark (Kümmerle et al. 2009).

A relations file has lines ``t1 t2 x y z roll pitch yaw``: the true motion from the robot's pose at
``t1`` to its pose at ``t2``, in the frame of the first. For each relation the estimated poses nearest
in time to ``t1`` and ``t2`` (each within ``max_dt``) give an estimated motion ``p1⁻¹ ⊕ p2``; the
errors are ``|Δ(x, y)|`` (metres) and ``|wrap(Δyaw)|`` (degrees). Relations without both poses are
not matched and not counted. Statistics: mean and standard deviation (n - 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.rows import numeric_rows
from ..se2 import relative, wrap_angle
from ..types import Trajectory

__all__ = ["Relations", "RelationsResult", "read_relations", "evaluate_relations", "nearest_index"]


@dataclass(frozen=True, eq=False)
class Relations:
    """Ground-truth relative motions.

    t1, t2: float64 (m,), seconds. motion: float64 (m, 3), (x, y, yaw) of the pose at t2 in the frame
    of the pose at t1.
    """

    t1: np.ndarray
    t2: np.ndarray
    motion: np.ndarray

    def __post_init__(self) -> None:
        t1 = np.asarray(self.t1, dtype=np.float64).reshape(-1)
        t2 = np.asarray(self.t2, dtype=np.float64).reshape(-1)
        motion = np.asarray(self.motion, dtype=np.float64)
        if motion.ndim != 2 or motion.shape[1] != 3 or not (t1.shape[0] == t2.shape[0] == motion.shape[0]):
            raise ValueError(
                f"relations need t1 (m,), t2 (m,), motion (m, 3); got {t1.shape}, {t2.shape}, {motion.shape}"
            )
        object.__setattr__(self, "t1", t1)
        object.__setattr__(self, "t2", t2)
        object.__setattr__(self, "motion", motion)

    def __len__(self) -> int:
        return int(self.t1.shape[0])


@dataclass(frozen=True, eq=False)
class RelationsResult:
    """Errors of an estimate against relations.

    trans_errors: float64 (matched,), metres; rot_errors_deg: float64 (matched,), degrees, both in the
    order of the matched relations. matched_mask: bool (total,), which relations were matched.
    Means are NaN with no match, standard deviations NaN with fewer than two.
    """

    trans_mean: float
    trans_std: float
    rot_mean_deg: float
    rot_std_deg: float
    matched: int
    total: int
    trans_errors: np.ndarray
    rot_errors_deg: np.ndarray
    matched_mask: np.ndarray
    max_dt: float = 0.1

    def as_dict(self) -> dict:
        """The summary numbers (NaN as None), for JSON."""

        def num(v: float) -> float | None:
            return None if math.isnan(v) else float(v)

        return {
            "trans_mean": num(self.trans_mean),
            "trans_std": num(self.trans_std),
            "rot_mean_deg": num(self.rot_mean_deg),
            "rot_std_deg": num(self.rot_std_deg),
            "matched": self.matched,
            "total": self.total,
            "max_dt": self.max_dt,
        }


def read_relations(path: str | Path) -> Relations:
    """Read a relations file (``t1 t2 x y z roll pitch yaw`` a line; ``#`` comments, blank lines skipped)."""
    src = str(path)
    rows = [values for _, values in numeric_rows(path, 8, "t1 t2 x y z roll pitch yaw")]
    if not rows:
        raise InputError(src, "no relations in file")
    a = np.array(rows, dtype=np.float64)
    return Relations(a[:, 0], a[:, 1], a[:, [2, 3, 7]])


def nearest_index(stamps: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For sorted ``stamps`` (n,) and query times ``t`` (m,): index of the nearest stamp, int64 (m,),
    and its absolute time difference, float64 (m,). Ties go to the earlier stamp."""
    stamps = np.asarray(stamps, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    n = stamps.shape[0]
    hi = np.clip(np.searchsorted(stamps, t), 0, n - 1)
    lo = np.clip(hi - 1, 0, n - 1)
    d_hi = np.abs(stamps[hi] - t)
    d_lo = np.abs(stamps[lo] - t)
    pick_lo = d_lo <= d_hi
    idx = np.where(pick_lo, lo, hi).astype(np.int64)
    return idx, np.where(pick_lo, d_lo, d_hi)


def evaluate_relations(traj: Trajectory, relations: Relations, max_dt: float = 0.1) -> RelationsResult:
    """Compare the estimated relative motions of ``traj`` with ``relations`` (see the module docstring)."""
    total = len(relations)
    if len(traj) == 0:
        mask = np.zeros(total, dtype=bool)
        i1 = i2 = np.zeros(0, dtype=np.int64)
        stamps, poses = traj.stamps, traj.poses
    else:
        order = np.argsort(traj.stamps, kind="stable")
        stamps, poses = traj.stamps[order], traj.poses[order]
        i1, d1 = nearest_index(stamps, relations.t1)
        i2, d2 = nearest_index(stamps, relations.t2)
        mask = (d1 <= max_dt) & (d2 <= max_dt)
        i1, i2 = i1[mask], i2[mask]
    est = relative(poses[i1], poses[i2]).reshape(-1, 3)
    true = relations.motion[mask]
    trans = np.hypot(est[:, 0] - true[:, 0], est[:, 1] - true[:, 1])
    rot = np.degrees(np.abs(wrap_angle(est[:, 2] - true[:, 2])))
    m = int(trans.shape[0])

    def mean(a: np.ndarray) -> float:
        return float(np.mean(a)) if m else math.nan

    def std(a: np.ndarray) -> float:
        return float(np.std(a, ddof=1)) if m > 1 else math.nan

    return RelationsResult(
        trans_mean=mean(trans),
        trans_std=std(trans),
        rot_mean_deg=mean(rot),
        rot_std_deg=std(rot),
        matched=m,
        total=total,
        trans_errors=trans,
        rot_errors_deg=rot,
        matched_mask=mask,
        max_dt=float(max_dt),
    )
