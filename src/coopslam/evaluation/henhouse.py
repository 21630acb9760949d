"""Scoring a map of a simulated hen house, like the paper's Tables 2–4, and a trajectory's ATE.

Each quantity of the truth file (house length, aisle width = cage distance, cage-row length) is
measured along every line the truth gives (:func:`coopslam.evaluation.measure.measure_line`); per
quantity: each value and its error (measured − true), the largest absolute error, the mean squared
error and its root. Lengths do not depend on the frame; the lines do: they are given in the
ground-truth frame, which is the map's frame when the SLAM run starts at the robot's first pose.
With an estimated trajectory and the ground truth, the trajectory is rigidly aligned to the ground
truth (2D Kabsch/Umeyama without scale) and the absolute trajectory error reported (ATE RMSE of the
positions); the same alignment then carries the lines into the map frame (``align_lines``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mapping.image import MapImage
from ..types import Trajectory
from .measure import MeasureError, measure_line
from .relations import nearest_index
from .truth import HenhouseTruth

__all__ = [
    "LineResult",
    "QuantityResult",
    "AteResult",
    "HenhouseEvaluation",
    "rigid_align_2d",
    "ate",
    "evaluate_henhouse",
    "format_tables",
    "QUANTITY_TITLES",
]

BAND_WIDTH = 0.4  # metres
CLEARANCE_SHARE = 0.6  # a band reaches at most this share of the way to a face beside its line


def _clearance(truth: HenhouseTruth, p_from, p_to) -> float:
    """Distance from the line p_from-p_to to the nearest outline segment that runs beside it: parallel
    (within 5 degrees), at least 1 m long and overlapping the line's span. Inf when there is none."""
    a, b = np.asarray(p_from, dtype=np.float64), np.asarray(p_to, dtype=np.float64)
    span = float(np.hypot(*(b - a)))
    u = (b - a) / span
    n = np.array([-u[1], u[0]])
    best = np.inf
    for x0, y0, x1, y1 in truth.outline_segments:
        d = np.array([x1 - x0, y1 - y0])
        length = np.hypot(*d)
        if length <= 0 or abs(u[0] * d[1] - u[1] * d[0]) > np.sin(np.radians(5.0)) * length:
            continue
        t0, t1 = sorted(((x0 - a[0]) * u[0] + (y0 - a[1]) * u[1], (x1 - a[0]) * u[0] + (y1 - a[1]) * u[1]))
        if t1 - t0 < 1.0 or t1 < 0.0 or t0 > span:  # short (a divider, a post), or not beside the line
            continue
        best = min(best, abs((x0 - a[0]) * n[0] + (y0 - a[1]) * n[1]))
    return float(best)

QUANTITY_TITLES = {
    "house_length": "House length",
    "aisle_width": "Aisle width (cage distance)",
    "row_length": "Cage-row length",
}


@dataclass(frozen=True)
class LineResult:
    label: str
    measured: float  # metres; NaN when the map gave no edge
    error: float  # measured − true; NaN when not measured
    note: str = ""  # why it was not measured


@dataclass(frozen=True)
class QuantityResult:
    name: str
    true_length: float
    lines: tuple[LineResult, ...]

    @property
    def errors(self) -> np.ndarray:
        e = np.array([r.error for r in self.lines], dtype=np.float64)
        return e[np.isfinite(e)]

    @property
    def n_measured(self) -> int:
        return int(self.errors.shape[0])

    @property
    def max_abs_error(self) -> float:
        e = self.errors
        return float(np.max(np.abs(e))) if e.size else float("nan")

    @property
    def mse(self) -> float:
        e = self.errors
        return float(np.mean(e**2)) if e.size else float("nan")

    @property
    def rmse(self) -> float:
        return float(np.sqrt(self.mse))

    @property
    def mean_error(self) -> float:
        e = self.errors
        return float(np.mean(e)) if e.size else float("nan")

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "true_length": self.true_length,
            "measured": self.n_measured,
            "total": len(self.lines),
            "max_abs_error": _num(self.max_abs_error),
            "mse": _num(self.mse),
            "rmse": _num(self.rmse),
            "mean_error": _num(self.mean_error),
            "lines": [
                {"label": r.label, "measured": _num(r.measured), "error": _num(r.error), "note": r.note}
                for r in self.lines
            ],
        }


@dataclass(frozen=True)
class AteResult:
    """Position errors after aligning the estimate to the ground truth: x_gt ≈ R(yaw) x_est + t."""

    rmse: float
    mean: float
    max: float
    matched: int
    total: int
    yaw: float  # radians, of the alignment
    translation: tuple[float, float]

    def as_dict(self) -> dict:
        return {
            "rmse": self.rmse,
            "mean": self.mean,
            "max": self.max,
            "matched": self.matched,
            "total": self.total,
            "alignment": {"yaw_deg": float(np.rad2deg(self.yaw)), "translation": list(self.translation)},
        }


@dataclass(frozen=True)
class HenhouseEvaluation:
    quantities: tuple[QuantityResult, ...]
    ate: AteResult | None = None
    lines_aligned: bool = False
    notes: tuple[str, ...] = field(default_factory=tuple)

    def quantity(self, name: str) -> QuantityResult:
        for q in self.quantities:
            if q.name == name:
                return q
        raise KeyError(name)

    def as_dict(self) -> dict:
        return {
            "quantities": [q.as_dict() for q in self.quantities],
            "ate": None if self.ate is None else self.ate.as_dict(),
            "lines_aligned": self.lines_aligned,
            "notes": list(self.notes),
        }


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def rigid_align_2d(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray]:
    """The rotation angle and translation (2,) minimising Σ |R src_i + t − dst_i|² (no scale).

    src, dst: float64 (n, 2), n ≥ 1 (n = 1 gives a pure translation)."""
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    # For 2D the optimal angle has a closed form: atan2(Σ a × b, Σ a · b).
    cross = np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    dot = np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    yaw = float(np.arctan2(cross, dot))
    c, s = np.cos(yaw), np.sin(yaw)
    t = md - np.array([c * ms[0] - s * ms[1], s * ms[0] + c * ms[1]])
    return yaw, t


def ate(estimate: Trajectory, groundtruth: Trajectory, max_dt: float = 0.05) -> AteResult | None:
    """ATE of ``estimate`` against ``groundtruth``: each estimated pose is paired with the ground-truth
    pose nearest in time (within max_dt); None when no pose pairs."""
    order = np.argsort(groundtruth.stamps, kind="stable")
    gstamps, gposes = groundtruth.stamps[order], groundtruth.poses[order]
    if len(estimate) == 0 or gstamps.size == 0:
        return None
    idx, dt = nearest_index(gstamps, estimate.stamps)
    ok = dt <= max_dt
    if not ok.any():
        return None
    src, dst = estimate.poses[ok, :2], gposes[idx[ok], :2]
    yaw, t = rigid_align_2d(src, dst)
    c, s = np.cos(yaw), np.sin(yaw)
    moved = np.column_stack((c * src[:, 0] - s * src[:, 1], s * src[:, 0] + c * src[:, 1])) + t
    err = np.hypot(*(moved - dst).T)
    return AteResult(
        rmse=float(np.sqrt(np.mean(err**2))),
        mean=float(np.mean(err)),
        max=float(np.max(err)),
        matched=int(ok.sum()),
        total=len(estimate),
        yaw=yaw,
        translation=(float(t[0]), float(t[1])),
    )


def evaluate_henhouse(
    truth: HenhouseTruth,
    m: MapImage,
    trajectory: Trajectory | None = None,
    groundtruth: Trajectory | None = None,
    *,
    align_lines: bool = True,
    max_dt: float = 0.05,
    band_width: float = BAND_WIDTH,
) -> HenhouseEvaluation:
    """Measure every truth line in map ``m``; with both trajectories, the ATE, and (``align_lines``)
    the lines moved into the map frame by the inverse of the trajectory alignment.

    band_width: metres across each line over which the faces are found (see
    :func:`~coopslam.evaluation.measure.measure_line`): wide enough to bridge the holes a map has in
    its wire-mesh faces. A line closer than that to a face running beside it (a cage-row line 0.15 m
    inside the row) gets a band of CLEARANCE_SHARE of its clearance each side, so the band stays off
    that face: a band across it measures along the face, not between the two faces that end the line."""
    result = ate(trajectory, groundtruth, max_dt) if trajectory is not None and groundtruth is not None else None
    notes = []
    if trajectory is not None and groundtruth is not None and result is None:
        notes.append(f"no estimated pose within {max_dt} s of a ground-truth pose: no ATE, lines not aligned")

    def to_map(p) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64)
        if result is None or not align_lines:
            return p
        c, s = np.cos(result.yaw), np.sin(result.yaw)
        q = p - np.array(result.translation)
        return np.array([c * q[0] + s * q[1], -s * q[0] + c * q[1]])

    quantities = []
    for q in truth.quantities:
        rows = []
        for ln in q.lines:
            width = min(band_width, 2.0 * CLEARANCE_SHARE * _clearance(truth, ln.p_from, ln.p_to))
            band = max(width / m.resolution, 1.0)
            try:
                r = measure_line(m, to_map(ln.p_from), to_map(ln.p_to), band=band, unknown=q.unknown)
                rows.append(LineResult(ln.label, r.length, r.length - q.true_length))
            except MeasureError as err:
                rows.append(LineResult(ln.label, float("nan"), float("nan"), str(err)))
        quantities.append(QuantityResult(q.name, q.true_length, tuple(rows)))
    return HenhouseEvaluation(tuple(quantities), result, result is not None and align_lines, tuple(notes))


def format_tables(ev: HenhouseEvaluation, title: str = "") -> str:
    """Plain-text tables, one per quantity: each measurement and its error, then max |error|, MSE, RMSE."""
    out = [title] if title else []
    for q in ev.quantities:
        name = QUANTITY_TITLES.get(q.name, q.name)
        out.append(f"{name}: true {q.true_length:.3f} m, {q.n_measured} of {len(q.lines)} measured")
        out.append(f"  {'#':>3}  {'where':<20} {'measured (m)':>12} {'error (m)':>10}")
        for i, r in enumerate(q.lines, start=1):
            if np.isfinite(r.measured):
                out.append(f"  {i:>3}  {r.label:<20} {r.measured:>12.3f} {r.error:>+10.3f}")
            else:
                out.append(f"  {i:>3}  {r.label:<20} {'-':>12} {'-':>10}  {r.note}")
        out.append(
            f"  max |error| {q.max_abs_error:.3f} m   MSE {q.mse:.6f} m²   RMSE {q.rmse:.3f} m   "
            f"mean error {q.mean_error:+.3f} m"
        )
        out.append("")
    if ev.ate is not None:
        a = ev.ate
        out.append(
            f"ATE after rigid alignment: RMSE {a.rmse:.3f} m, mean {a.mean:.3f} m, max {a.max:.3f} m "
            f"({a.matched} of {a.total} poses matched; alignment yaw {np.rad2deg(a.yaw):+.3f} deg, "
            f"t = ({a.translation[0]:+.3f}, {a.translation[1]:+.3f}) m)"
        )
        out.append(f"lines {'moved into the map frame by that alignment' if ev.lines_aligned else 'used as given'}")
    out.extend(ev.notes)
    return "\n".join(out).rstrip() + "\n"
