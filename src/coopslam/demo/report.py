"""Figures and the HTML page of the hen-house experiment (:mod:`coopslam.demo.experiment`).

Each ``plot_*`` function draws into an ``Axes`` it is given; :func:`write_report` puts the figures
(PNG files beside it, also embedded) and the tables into one ``report.html``.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..evaluation.henhouse import QUANTITY_TITLES, HenhouseEvaluation
from ..evaluation.truth import HenhouseTruth
from ..mapping.image import MapImage
from ..types import Trajectory

__all__ = [
    "to_map_frame",
    "plot_map",
    "plot_errors",
    "plot_trajectories",
    "comparison_tables",
    "save_figures",
    "write_report",
]

COLOURS = {"gmapping": "tab:orange", "improved": "tab:blue"}


def _title(quantity: str) -> str:
    return QUANTITY_TITLES.get(quantity, quantity)


def _colour(name: str, k: int) -> str:
    return COLOURS.get(name, f"C{k + 2}")


def to_map_frame(ev: HenhouseEvaluation | None, xy: np.ndarray) -> np.ndarray:
    """Ground-truth-frame points (n, 2) in a map's frame, by the inverse of its trajectory alignment."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if ev is None or ev.ate is None or not ev.lines_aligned:
        return xy
    c, s = np.cos(ev.ate.yaw), np.sin(ev.ate.yaw)
    q = xy - np.array(ev.ate.translation)
    return np.column_stack((c * q[:, 0] + s * q[:, 1], -s * q[:, 0] + c * q[:, 1]))


def _to_gt_frame(ev: HenhouseEvaluation | None, xy: np.ndarray) -> np.ndarray:
    if ev is None or ev.ate is None:
        return xy
    c, s = np.cos(ev.ate.yaw), np.sin(ev.ate.yaw)
    return np.column_stack((c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1])) + np.array(ev.ate.translation)


def plot_map(ax, m: MapImage, truth: HenhouseTruth, ev: HenhouseEvaluation | None = None, title: str = "") -> None:
    """The map as map_server sees it (white free, black occupied, grey unknown) with the true outline in
    red, in the map frame."""
    h, w = m.shape
    ox, oy, _ = m.origin
    img = np.choose(m.trinary() + 1, [0.8, 1.0, 0.0])
    ax.imshow(img, origin="lower", cmap="gray", vmin=0, vmax=1, interpolation="nearest",
              extent=(ox, ox + w * m.resolution, oy, oy + h * m.resolution))
    seg = truth.outline_segments
    if seg.size:
        a, b = to_map_frame(ev, seg[:, :2]), to_map_frame(ev, seg[:, 2:])
        ax.plot(np.stack((a[:, 0], b[:, 0])), np.stack((a[:, 1], b[:, 1])), color="red", lw=0.5, alpha=0.8)
    for x, y, r in truth.outline_circles:
        (cx, cy), = to_map_frame(ev, np.array([[x, y]]))
        ax.add_patch(_circle(cx, cy, r))
    lo, hi = _outline_box(truth, ev)
    ax.set_xlim(lo[0] - 1.0, hi[0] + 1.0)
    ax.set_ylim(lo[1] - 0.5, hi[1] + 0.5)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _circle(x: float, y: float, r: float):
    from matplotlib.patches import Circle

    return Circle((x, y), r, fill=False, color="red", lw=0.5)


def _outline_box(truth: HenhouseTruth, ev: HenhouseEvaluation | None) -> tuple[np.ndarray, np.ndarray]:
    pts = to_map_frame(ev, truth.outline_segments.reshape(-1, 2))
    return pts.min(axis=0), pts.max(axis=0)


def plot_errors(ax, quantity: str, evaluations: Mapping[str, HenhouseEvaluation]) -> None:
    """Errors (cm) of each measurement of ``quantity``, one line per preset (the paper's Figures 13–15)."""
    true = None
    for k, (name, ev) in enumerate(evaluations.items()):
        q = ev.quantity(quantity)
        true = q.true_length
        err = np.array([r.error for r in q.lines]) * 100.0
        ax.plot(np.arange(1, len(err) + 1), err, "o-", ms=4, lw=1, color=_colour(name, k),
                label=f"{name} (max |e| {q.max_abs_error * 100:.1f} cm, RMSE {q.rmse * 100:.1f} cm)")
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set_xlabel("measurement")
    ax.set_ylabel("error (cm)")
    ax.set_title(f"{_title(quantity)}: true {true:.2f} m", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def plot_trajectories(
    ax, groundtruth: Trajectory, trajectories: Mapping[str, Trajectory], evaluations: Mapping[str, HenhouseEvaluation],
    odometry: Trajectory | None = None,
) -> None:
    """Ground truth, odometry and each preset's trajectory (aligned to the ground truth), in the GT frame."""
    ax.plot(groundtruth.poses[:, 0], groundtruth.poses[:, 1], color="black", lw=1.2, label="ground truth")
    if odometry is not None:
        ax.plot(odometry.poses[:, 0], odometry.poses[:, 1], color="grey", lw=0.8, ls="--", label="odometry")
    for k, (name, tr) in enumerate(trajectories.items()):
        ev = evaluations.get(name)
        xy = _to_gt_frame(ev, tr.poses[:, :2])
        ate = f", ATE {ev.ate.rmse:.3f} m" if ev is not None and ev.ate is not None else ""
        ax.plot(xy[:, 0], xy[:, 1], color=_colour(name, k), lw=0.9, label=f"{name}{ate}")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")


def comparison_tables(truth: HenhouseTruth, evaluations: Mapping[str, HenhouseEvaluation]) -> list[dict]:
    """Per quantity: rows (label, true, then measured and error per preset) and the summary per preset."""
    out = []
    names = list(evaluations)
    for q in truth.quantities:
        per = {n: evaluations[n].quantity(q.name) for n in names}
        rows = []
        for i, ln in enumerate(q.lines):
            rows.append({"label": ln.label, **{n: (per[n].lines[i].measured, per[n].lines[i].error) for n in names}})
        summary = {n: {"max": per[n].max_abs_error, "mse": per[n].mse, "rmse": per[n].rmse,
                       "measured": per[n].n_measured} for n in names}
        out.append({"name": q.name, "true": q.true_length, "rows": rows, "summary": summary})
    return out


def comparison_text(truth: HenhouseTruth, evaluations: Mapping[str, HenhouseEvaluation]) -> str:
    """The comparison tables as Markdown."""
    names = list(evaluations)
    lines = []
    for t in comparison_tables(truth, evaluations):
        lines.append(f"### {_title(t['name'])} (true {t['true']:.3f} m)")
        lines.append("")
        head = " | ".join(f"{n} (m) | {n} error (m)" for n in names)
        lines.append(f"| # | where | {head} |")
        lines.append("|" + " --- |" * (2 + 2 * len(names)))
        for i, r in enumerate(t["rows"], start=1):
            cells = " | ".join(_cells(*r[n]) for n in names)
            lines.append(f"| {i} | {r['label']} | {cells} |")
        for key, label in (("max", "max abs error (m)"), ("mse", "mean squared error (m²)"), ("rmse", "RMSE (m)")):
            fmt = "{:.6f}" if key == "mse" else "{:.3f}"
            cells = " | ".join(f" | {_fmt(t['summary'][n][key], fmt)}" for n in names)
            lines.append(f"| | {label} | {cells} |")
        lines.append("")
    return "\n".join(lines)


def _fmt(v: float, fmt: str = "{:.3f}") -> str:
    return fmt.format(v) if np.isfinite(v) else "-"


def _cells(measured: float, error: float) -> str:
    return f"{_fmt(measured)} | {_fmt(error, '{:+.3f}')}"


def save_figures(
    out_dir: Path,
    truth: HenhouseTruth,
    maps: Mapping[str, MapImage],
    evaluations: Mapping[str, HenhouseEvaluation],
    trajectories: Mapping[str, Trajectory],
    groundtruth: Trajectory,
    odometry: Trajectory | None = None,
) -> dict[str, Path]:
    """Write maps.png (the maps with the true outline), one error figure per quantity, trajectories.png."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    files: dict[str, Path] = {}
    names = list(maps)
    lo, hi = _outline_box(truth, None)
    span = hi - lo
    wide = span[0] > 2.5 * span[1]
    if wide:  # a long house: the maps one above the other
        fig, axes = plt.subplots(len(names), 1, figsize=(16, 0.7 + len(names) * (16 * span[1] / span[0] + 1.2)))
    else:
        fig, axes = plt.subplots(1, len(names), figsize=(6.5 * len(names), 6.5 * span[1] / span[0] + 1.5))
    for ax, name in zip(np.atleast_1d(axes), names):
        plot_map(ax, maps[name], truth, evaluations.get(name), title=f"{name}: map with the true outline (red)")
    fig.tight_layout()
    files["maps"] = out_dir / "maps.png"
    fig.savefig(files["maps"], dpi=150)
    plt.close(fig)

    for q in truth.quantities:
        fig, ax = plt.subplots(figsize=(7, 3.6))
        plot_errors(ax, q.name, evaluations)
        fig.tight_layout()
        files[q.name] = out_dir / f"errors_{q.name}.png"
        fig.savefig(files[q.name], dpi=120)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(16, max(3.0, 16 * span[1] / span[0] + 1.5)) if wide else (8, 6))
    plot_trajectories(ax, groundtruth, trajectories, evaluations, odometry)
    fig.tight_layout()
    files["trajectories"] = out_dir / "trajectories.png"
    fig.savefig(files["trajectories"], dpi=120)
    plt.close(fig)
    return files


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    alt = html.escape(alt)
    return f'<figure><img alt="{alt}" src="data:image/png;base64,{data}"><figcaption>{alt}</figcaption></figure>'


def write_report(
    path: Path,
    truth: HenhouseTruth,
    evaluations: Mapping[str, HenhouseEvaluation],
    figures: Mapping[str, Path],
    facts: Mapping[str, str],
    runs: Mapping[str, Mapping[str, str]],
) -> Path:
    """A self-contained report.html: the facts of the run, per-preset summaries, tables, figures."""
    names = list(evaluations)
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>coopslam hen-house experiment</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #ccc;padding:2px 8px;"
        "text-align:right}.l{text-align:left}img{max-width:100%}"
        "figure{margin:1em 0}figcaption{font-size:0.9em;color:#555}.sum td{font-weight:bold}</style></head><body>",
        "<h1>Hen-house mapping experiment</h1>",
        "<p>A simulated layered-cage house mapped by GMapping and by the improved method (point-to-line ICP "
        "matching and classified resampling); lengths measured on each map along the lines of the truth file, "
        "as in the paper's Tables 2–4 and Figures 13–15.</p>",
        "<table>"
        + "".join(f"<tr><th class='l'>{e(k)}</th><td class='l'>{e(v)}</td></tr>" for k, v in facts.items())
        + "</table>",
        "<h2>Summary</h2><table><tr><th class='l'>preset</th>"
        + "".join(f"<th>{e(_title(q.name))}<br>max |error| / RMSE (m)</th>" for q in truth.quantities)
        + "<th>ATE RMSE (m)</th>" + "".join(f"<th>{e(k)}</th>" for k in next(iter(runs.values()), {}))
        + "</tr>",
    ]
    for name in names:
        ev = evaluations[name]
        cells = "".join(
            f"<td>{_fmt(ev.quantity(q.name).max_abs_error)} / {_fmt(ev.quantity(q.name).rmse)}</td>"
            for q in truth.quantities
        )
        ate = _fmt(ev.ate.rmse) if ev.ate is not None else "-"
        extra = "".join(f"<td>{e(v)}</td>" for v in runs.get(name, {}).values())
        parts.append(f"<tr><td class='l'>{e(name)}</td>{cells}<td>{ate}</td>{extra}</tr>")
    parts.append("</table>")
    if "maps" in figures:
        parts.append(_img(figures["maps"], "The maps, with the true outline of the house in red"))
    parts.append("<h2>Measurements</h2>")
    for t in comparison_tables(truth, evaluations):
        parts.append(f"<h3>{e(_title(t['name']))} (true {t['true']:.3f} m)</h3>")
        head = "".join(f"<th>{e(n)} (m)</th><th>{e(n)} error (m)</th>" for n in names)
        rows = [f"<table><tr><th>#</th><th class='l'>where</th>{head}</tr>"]
        for i, r in enumerate(t["rows"], start=1):
            cells = "".join(f"<td>{_fmt(r[n][0])}</td><td>{_fmt(r[n][1], '{:+.3f}')}</td>" for n in names)
            rows.append(f"<tr><td>{i}</td><td class='l'>{e(r['label'])}</td>{cells}</tr>")
        for key, label in (("max", "max |error|"), ("mse", "mean squared error (m²)"), ("rmse", "RMSE")):
            fmt = "{:.6f}" if key == "mse" else "{:.3f}"
            cells = "".join(f"<td></td><td>{_fmt(t['summary'][n][key], fmt)}</td>" for n in names)
            rows.append(f"<tr class='sum'><td></td><td class='l'>{label}</td>{cells}</tr>")
        rows.append("</table>")
        parts.extend(rows)
        if t["name"] in figures:
            parts.append(_img(figures[t["name"]], f"Errors of the {_title(t['name']).lower()} measurements"))
    if "trajectories" in figures:
        parts.append("<h2>Trajectories</h2>")
        parts.append(_img(figures["trajectories"], "Ground truth, odometry and the estimates after rigid alignment"))
    parts.append("</body></html>")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
