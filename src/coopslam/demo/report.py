"""Figures and the HTML page of the hen-house experiment (:mod:`coopslam.demo.experiment`).

Each ``plot_*`` function draws into an ``Axes`` it is given; the errors get one panel per run, each
with its own axis in cm, since GMapping's can be metres where the improved method's are millimetres.
:func:`write_report` puts the figures (PNG files beside it, also embedded), the tables, the command,
version and configuration of each run and the list of output files into one ``report.html``.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..evaluation.henhouse import QUANTITY_TITLES, AteResult, HenhouseEvaluation, ate
from ..evaluation.relations import nearest_index
from ..evaluation.truth import HenhouseTruth
from ..mapping.image import MapImage
from ..types import Trajectory

__all__ = [
    "to_map_frame",
    "plot_map",
    "plot_errors",
    "plot_path_errors",
    "path_errors",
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


def plot_errors(ax, quantity: str, name: str, ev: HenhouseEvaluation, colour: str = "C0") -> None:
    """The errors (cm) of one run's measurements of ``quantity``, one point per line, on an axis of its
    own (the paper's Figures 13–15); lines that could not be measured are marked on the zero line."""
    q = ev.quantity(quantity)
    err = np.array([r.error for r in q.lines]) * 100.0
    k = np.arange(1, len(err) + 1)
    ok = np.isfinite(err)
    ax.plot(k[ok], err[ok], "o-", ms=4, lw=1, color=colour)
    if not ok.all():
        ax.plot(k[~ok], np.zeros((~ok).sum()), "x", ms=6, color="red", label="not measured")
        ax.legend(fontsize=8, loc="upper right")
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set_ylabel("error (cm)")
    missed = f", {len(err) - ok.sum()} of {len(err)} not measured" if not ok.all() else ""
    ax.set_title(f"{name}: max |error| {q.max_abs_error * 100:.1f} cm, RMSE {q.rmse * 100:.1f} cm{missed}",
                 fontsize=9, loc="left")
    ax.grid(alpha=0.3)


def path_errors(estimate: Trajectory, groundtruth: Trajectory, alignment: AteResult | None = None,
                max_dt: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(distance along the ground truth at each paired pose (m), position error there (m)) of
    ``estimate`` after the rigid alignment of the ATE (``alignment``, or computed here); empty arrays
    when no pose pairs."""
    order = np.argsort(groundtruth.stamps, kind="stable")
    gs, gp = groundtruth.stamps[order], groundtruth.poses[order]
    if alignment is None:
        alignment = ate(estimate, groundtruth, max_dt)
    if alignment is None or len(estimate) == 0:
        return np.zeros(0), np.zeros(0)
    idx, dt = nearest_index(gs, estimate.stamps)
    ok = dt <= max_dt
    travelled = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(gp[:, :2], axis=0).T))))
    c, s = np.cos(alignment.yaw), np.sin(alignment.yaw)
    xy = estimate.poses[ok, :2]
    moved = np.column_stack((c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]))
    moved += np.array(alignment.translation)
    return travelled[idx[ok]], np.hypot(*(moved - gp[idx[ok], :2]).T)


def plot_path_errors(ax, name: str, distance: np.ndarray, error: np.ndarray, colour: str = "C0") -> None:
    """One run's position error (cm) along the path, after rigid alignment, on an axis of its own."""
    ax.plot(distance, error * 100.0, lw=0.9, color=colour)
    if error.size:
        rmse = float(np.sqrt(np.mean(error**2)))
        ax.set_title(f"{name}: ATE RMSE {rmse * 100:.1f} cm, max {error.max() * 100:.1f} cm", fontsize=9, loc="left")
    else:
        ax.set_title(f"{name}: no pose paired with the ground truth", fontsize=9, loc="left")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("error (cm)")
    ax.grid(alpha=0.3)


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
    """Write maps.png (the maps with the true outline), errors_<quantity>.png (one panel per run) and
    path_errors.png (each run's position error along the path, and the odometry's, one panel each)."""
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

    runs = list(evaluations)
    for q in truth.quantities:
        fig, axes = plt.subplots(len(runs), 1, figsize=(7, 0.6 + 2.0 * len(runs)), sharex=True, squeeze=False)
        for k, (ax, name) in enumerate(zip(axes[:, 0], runs)):
            plot_errors(ax, q.name, name, evaluations[name], _colour(name, k))
        axes[-1, 0].set_xlabel("measuring line")
        fig.suptitle(f"{_title(q.name)}: true {q.true_length:.2f} m; error of each measurement", fontsize=10)
        fig.tight_layout()
        files[q.name] = out_dir / f"errors_{q.name}.png"
        fig.savefig(files[q.name], dpi=120)
        plt.close(fig)

    panels = [(name, trajectories[name], _colour(name, k), evaluations[name].ate if name in evaluations else None)
              for k, name in enumerate(trajectories)]
    if odometry is not None:
        panels.insert(0, ("odometry", odometry, "grey", None))
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 0.6 + 1.9 * len(panels)), sharex=True, squeeze=False)
    for ax, (name, tr, colour, alignment) in zip(axes[:, 0], panels):
        plot_path_errors(ax, name, *path_errors(tr, groundtruth, alignment), colour)
    axes[-1, 0].set_xlabel("distance along the path (m)")
    fig.suptitle("Position error along the path, after rigid alignment to the ground truth", fontsize=10)
    fig.tight_layout()
    files["path_errors"] = out_dir / "path_errors.png"
    fig.savefig(files["path_errors"], dpi=120)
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
    *,
    configs: Mapping[str, str] | None = None,
    outputs: Mapping[str, str] | None = None,
) -> Path:
    """A self-contained report.html: the facts of the experiment (command, version, house, sensor...),
    per-run summaries, tables, figures, each run's configuration (``configs``: name -> its config.yaml
    text) and the output files (``outputs``: path relative to the page -> what it holds)."""
    names = list(evaluations)
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>coopslam hen-house experiment</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #ccc;padding:2px 8px;"
        "text-align:right}.l{text-align:left}img{max-width:100%}pre{background:#f6f6f6;padding:0.5em;"
        "font-size:0.85em;overflow:auto}code{font-size:0.95em}"
        "figure{margin:1em 0}figcaption{font-size:0.9em;color:#555}.sum td{font-weight:bold}</style></head><body>",
        "<h1>Hen-house mapping experiment</h1>",
        "<p>A simulated layered-cage house mapped by GMapping and by the improved method (point-to-line ICP "
        "matching and classified resampling); lengths measured on each map along the lines of the truth file, "
        "as in the paper's Tables 2–4 and Figures 13–15.</p>",
        "<table>"
        + "".join(f"<tr><th class='l'>{e(k)}</th><td class='l'>{e(v)}</td></tr>" for k, v in facts.items())
        + "</table>",
        "<h2>Summary</h2><table><tr><th class='l'>run</th>"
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
        extra = "".join(f"<td class='l'>{e(v)}</td>" for v in runs.get(name, {}).values())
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
            parts.append(_img(figures[t["name"]], f"Errors of the {_title(t['name']).lower()} measurements, "
                                                  "one panel per run (each its own scale)"))
    if "path_errors" in figures:
        parts.append("<h2>Trajectories</h2>")
        parts.append(_img(figures["path_errors"], "Position error along the path after rigid alignment to the "
                                                  "ground truth: the odometry and each run, each its own scale"))
    if configs:
        parts.append("<h2>Configuration of each run</h2>")
        for name, text in configs.items():
            parts.append(f"<details><summary><code>{e(name)}/config.yaml</code> (in this folder, again: "
                         f"<code>coopslam map sim/henhouse.clf --out {e(name)}-again --config {e(name)}/config.yaml"
                         f"</code>)</summary><pre>{e(text)}</pre></details>")
    if outputs:
        parts.append("<h2>Files</h2><table>")
        for rel, what in outputs.items():
            parts.append(f"<tr><td class='l'><a href='{e(rel)}'><code>{e(rel)}</code></a></td>"
                         f"<td class='l'>{e(what)}</td></tr>")
        parts.append("</table>")
    parts.append("</body></html>")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
