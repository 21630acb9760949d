"""The truth file of a simulated house (YAML): true lengths, where to measure them, the outline.

What :mod:`coopslam.evaluation.henhouse` measures a map against; the simulator (:mod:`coopslam.sim`)
writes it through :func:`write_truth`.

Every coordinate is in the *ground-truth frame*: the frame of the TUM ground truth, whose first pose
is the robot's start pose (0, 0, 0) — also the frame a SLAM map of the log starts in. Schema::

    format: coopslam-henhouse-truth
    version: 1
    frame: <one line saying what the frame is>
    start_in_house: [x, y, yaw]        # the robot's start in the house frame (see coopslam.sim.henhouse)
    seed: 0                            # or null
    files: {log: henhouse.clf, groundtruth: groundtruth.tum}   # relative to the truth file
    lengths: {house_length: 98.0, aisle_width: 0.82, row_length: 91.3, ...}   # nominal, metres
    quantities:                        # what `coopslam eval henhouse` measures
      - name: house_length
        true_length: 98.0              # edge to edge along each line, metres
        unknown: 0.0                   # value of unknown cells when measuring (0 see through, 1 a face)
        lines:                         # edge_from/edge_to: the true faces a measurement should find
          - {label: aisle 1 y+0.00, from: [x, y], to: [x, y], edge_from: [x, y], edge_to: [x, y]}
    outline:                           # for drawing: segments x0 y0 x1 y1 kind, circles x y r kind
      segments: [[...], ...]
      circles: [[...], ...]
    params: {...}                      # the SimulationParams used

A line's two edges are the first surfaces met from ``from`` looking towards ``to`` and from ``to``
looking back (:func:`coopslam.evaluation.measure.measure_line`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ..errors import InputError, OutputError

__all__ = ["TruthLine", "TruthQuantity", "HenhouseTruth", "write_truth", "read_truth", "FORMAT"]

FORMAT = "coopslam-henhouse-truth"
VERSION = 1
FRAME_NOTE = "ground truth: the robot's start pose is (0, 0, 0); metres, radians"


@dataclass(frozen=True)
class TruthLine:
    """Where to measure, and (when known) the true faces a measurement along it should find."""

    label: str
    p_from: tuple[float, float]
    p_to: tuple[float, float]
    edge_from: tuple[float, float] | None = None
    edge_to: tuple[float, float] | None = None


@dataclass(frozen=True)
class TruthQuantity:
    """A length to measure along each of ``lines``; ``unknown``: what unknown map cells count as
    (see :mod:`coopslam.evaluation.measure`): 0 for solid faces, 1 for wire mesh a map leaves unknown."""

    name: str
    true_length: float
    lines: tuple[TruthLine, ...]
    unknown: float = 0.0


@dataclass(frozen=True, eq=False)
class HenhouseTruth:
    """A truth file in memory. outline_segments: float64 (K, 4); outline_circles: float64 (M, 3)."""

    quantities: tuple[TruthQuantity, ...]
    lengths: dict[str, float]
    start_in_house: tuple[float, float, float]
    outline_segments: np.ndarray
    outline_segment_kinds: tuple[str, ...]
    outline_circles: np.ndarray
    outline_circle_kinds: tuple[str, ...]
    files: dict[str, str] = field(default_factory=dict)
    seed: int | None = None
    params: dict = field(default_factory=dict)

    def quantity(self, name: str) -> TruthQuantity:
        for q in self.quantities:
            if q.name == name:
                return q
        raise KeyError(name)

    def file(self, key: str, truth_path: str | Path) -> Path | None:
        """Path of a file the truth names (``log``, ``groundtruth``), resolved beside ``truth_path``."""
        name = self.files.get(key)
        return None if not name else Path(truth_path).parent / name

    def as_dict(self) -> dict:
        def r(v) -> float:
            return round(float(v), 6)

        return {
            "format": FORMAT,
            "version": VERSION,
            "frame": FRAME_NOTE,
            "start_in_house": [r(v) for v in self.start_in_house],
            "seed": self.seed,
            "files": dict(self.files),
            "lengths": {k: r(v) for k, v in self.lengths.items()},
            "quantities": [
                {
                    "name": q.name,
                    "true_length": r(q.true_length),
                    "unknown": float(q.unknown),
                    "lines": [_line_dict(ln, r) for ln in q.lines],
                }
                for q in self.quantities
            ],
            "outline": {
                "segments": [
                    [*(r(v) for v in s), k] for s, k in zip(self.outline_segments, self.outline_segment_kinds)
                ],
                "circles": [[*(r(v) for v in c), k] for c, k in zip(self.outline_circles, self.outline_circle_kinds)],
            },
            "params": self.params,
        }


def _line_dict(ln: TruthLine, r) -> dict:
    d = {"label": ln.label, "from": [r(v) for v in ln.p_from], "to": [r(v) for v in ln.p_to]}
    if ln.edge_from is not None and ln.edge_to is not None:
        d["edge_from"] = [r(v) for v in ln.edge_from]
        d["edge_to"] = [r(v) for v in ln.edge_to]
    return d


class _Dumper(yaml.SafeDumper):
    pass


def _flow_list(dumper: yaml.SafeDumper, data: list):
    flow = all(not isinstance(v, (list, dict)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _flow_list)


def write_truth(path: str | Path, truth: HenhouseTruth) -> Path:
    path = Path(path)
    try:
        with open(path, "w", encoding="utf-8", newline="\n") as f:
            yaml.dump(truth.as_dict(), f, Dumper=_Dumper, sort_keys=False, width=120)
    except OSError as err:
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from err
    return path


def read_truth(path: str | Path) -> HenhouseTruth:
    """Read a truth file; :class:`~coopslam.errors.InputError` when it is missing or malformed."""
    path = Path(path)
    src = str(path)
    try:
        d = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise InputError(src, "truth file not found") from err
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise InputError(src, f"not a truth file: {err}") from err
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise InputError(src, f"not a {FORMAT} file (no 'format: {FORMAT}')")
    if d.get("version") != VERSION:
        raise InputError(src, f"truth file version {d.get('version')!r} is not {VERSION}")
    try:
        quantities = tuple(
            TruthQuantity(
                str(q["name"]),
                float(q["true_length"]),
                tuple(
                    TruthLine(
                        str(ln["label"]), _xy(ln["from"]), _xy(ln["to"]),
                        _xy(ln["edge_from"]) if "edge_from" in ln else None,
                        _xy(ln["edge_to"]) if "edge_to" in ln else None,
                    )
                    for ln in q.get("lines") or []
                ),
                float(q.get("unknown", 0.0)),
            )
            for q in d["quantities"]
        )
        outline = d.get("outline") or {}
        segs = outline.get("segments") or []
        circs = outline.get("circles") or []
        start = tuple(float(v) for v in d["start_in_house"])
        if len(start) != 3:
            raise ValueError("start_in_house needs x, y, yaw")
        return HenhouseTruth(
            quantities=quantities,
            lengths={str(k): float(v) for k, v in (d.get("lengths") or {}).items()},
            start_in_house=start,  # type: ignore[arg-type]
            outline_segments=np.array([s[:4] for s in segs], dtype=np.float64).reshape(-1, 4),
            outline_segment_kinds=tuple(str(s[4]) for s in segs),
            outline_circles=np.array([c[:3] for c in circs], dtype=np.float64).reshape(-1, 3),
            outline_circle_kinds=tuple(str(c[3]) for c in circs),
            files={str(k): str(v) for k, v in (d.get("files") or {}).items() if v},
            seed=None if d.get("seed") is None else int(d["seed"]),
            params=d.get("params") or {},
        )
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise InputError(src, f"malformed truth file: {type(err).__name__}: {err}") from err


def _xy(v) -> tuple[float, float]:
    if len(v) != 2:
        raise ValueError(f"expected a point [x, y], got {v!r}")
    return float(v[0]), float(v[1])
