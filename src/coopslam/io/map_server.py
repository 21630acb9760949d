"""Map files in ROS ``map_server`` form: an 8-bit PGM image plus a YAML description.

Pixel values written: 0 occupied, 254 free, 205 unknown (``negate: 0``), so ``map_server`` and Nav2 read
them unchanged with ``occupied_thresh: 0.65`` and ``free_thresh: 0.196``.
Array convention inside coopslam: row 0 is the *bottom* of the map (smallest y), column 0 the smallest x;
the PGM is written top row first, as image viewers and map_server expect.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from ..errors import InputError, OutputError
from ..mapping.image import FREE_THRESH, OCCUPIED_THRESH, MapImage
from ..yamlfile import read_yaml

__all__ = ["write_map", "write_pgm", "write_map_yaml", "read_map", "map_pixels", "OCCUPIED", "FREE", "UNKNOWN"]

OCCUPIED, FREE, UNKNOWN = 0, 254, 205


ORIGIN_DIGITS = 6  # the origin in map.yaml, rounded to 1e-6 m (rad): -1.6000000000000005 is written -1.6


def _tidy(v: float) -> float:
    """``v`` without float noise in the YAML (and -0.0 as 0.0)."""
    return round(float(v), ORIGIN_DIGITS) + 0.0


def _pixels(m: MapImage, occupied_thresh: float, free_thresh: float) -> np.ndarray:
    t = m.trinary(occupied_thresh, free_thresh)
    img = np.full(t.shape, UNKNOWN, dtype=np.uint8)
    img[t == 1] = OCCUPIED
    img[t == 0] = FREE
    return img[::-1]  # top row first


def map_pixels(m: MapImage, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH) -> np.ndarray:
    """The uint8 (H, W) image written to the PGM, top row first (0 occupied, 254 free, 205 unknown)."""
    return _pixels(m, occupied_thresh, free_thresh)


def write_map(stem: str | Path, m: MapImage, occupied_thresh: float = OCCUPIED_THRESH,
              free_thresh: float = FREE_THRESH) -> tuple[Path, Path]:
    """Write ``stem.pgm`` and ``stem.yaml``; returns both paths. Cells with probability above
    ``occupied_thresh`` are written occupied, below ``free_thresh`` free, the rest unknown; the YAML
    always carries map_server's standard thresholds, which read those three pixel values back exactly."""
    stem = Path(stem)
    pgm, yml = stem.with_suffix(".pgm"), stem.with_suffix(".yaml")
    try:
        write_pgm(pgm, m, occupied_thresh, free_thresh)
        write_map_yaml(yml, m, pgm.name)
    except OSError as err:
        raise OutputError(f"{stem.parent}: cannot write map: {err.strerror or err}") from err
    return pgm, yml


def write_pgm(path: str | Path, m: MapImage, occupied_thresh: float = OCCUPIED_THRESH,
              free_thresh: float = FREE_THRESH) -> None:
    """The map's image alone (as :func:`write_map` writes it). Raises OSError."""
    img = _pixels(m, occupied_thresh, free_thresh)
    h, w = img.shape
    with open(path, "wb") as f:
        f.write(f"P5\n# coopslam\n{w} {h}\n255\n".encode("ascii"))
        f.write(np.ascontiguousarray(img).tobytes())


def write_map_yaml(path: str | Path, m: MapImage, image: str) -> None:
    """The map's YAML alone, naming ``image`` (the PGM's file name, beside it). Raises OSError."""
    meta = {
        "image": image,
        "mode": "trinary",
        "resolution": float(m.resolution),
        "origin": [_tidy(v) for v in m.origin],
        "negate": 0,
        "occupied_thresh": OCCUPIED_THRESH,
        "free_thresh": FREE_THRESH,
    }
    with open(path, "w") as f:
        yaml.safe_dump(meta, f, sort_keys=False)


def _read_pgm(path: Path) -> np.ndarray:
    try:
        from PIL import Image

        with Image.open(path) as im:
            return np.asarray(im.convert("L"), dtype=np.uint8)
    except FileNotFoundError as err:
        raise InputError(str(path), "map image not found") from err
    except Exception as err:  # Pillow raises many types for a broken image
        raise InputError(str(path), f"cannot read map image: {err}") from err


def read_map(yaml_path: str | Path) -> MapImage:
    """Read a map_server YAML + image into a :class:`MapImage` (values as map_server interprets them).
    InputError naming the file for anything wrong with either: a value that is not a number, a
    resolution that is not positive, an origin that is not finite."""
    yaml_path = Path(yaml_path)
    src = str(yaml_path)
    meta = read_yaml(yaml_path, "map file not found")
    if not isinstance(meta, dict) or not {"image", "resolution", "origin"} <= meta.keys():
        raise InputError(src, "map YAML needs 'image', 'resolution' and 'origin'")
    origin = meta["origin"]
    try:
        res = _number(meta["resolution"])
        if not isinstance(origin, (list, tuple)) or not 2 <= len(origin) <= 3:
            raise ValueError
        org = (_number(origin[0]), _number(origin[1]), _number(origin[2]) if len(origin) > 2 else 0.0)
    except ValueError:
        raise InputError(src, "'resolution' and 'origin' must be a number and [x, y, yaw]") from None
    if not (math.isfinite(res) and res > 0):
        raise InputError(src, f"resolution must be a positive number of metres, got {meta['resolution']!r}")
    if not all(math.isfinite(v) for v in org):
        raise InputError(src, f"origin must be finite, got {origin!r}")
    try:
        negate = meta.get("negate", 0)
        if negate not in (0, 1):  # True and False too
            raise ValueError
        occ_t = _number(meta.get("occupied_thresh", OCCUPIED_THRESH))
        free_t = _number(meta.get("free_thresh", FREE_THRESH))
    except ValueError:
        raise InputError(src, "'negate' must be 0 or 1, the thresholds numbers") from None
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise InputError(src, f"need 0 <= free_thresh <= occupied_thresh <= 1, got {free_t} and {occ_t}")
    mode = str(meta.get("mode", "trinary"))
    img = _read_pgm(yaml_path.parent / str(meta["image"]))
    v = img.astype(np.float64)
    p = v / 255.0 if negate else (255.0 - v) / 255.0
    if mode == "trinary":
        unknown = (p <= occ_t) & (p >= free_t)
        p = np.where(p > occ_t, 1.0, np.where(p < free_t, 0.0, np.nan))
        p[unknown] = np.nan
    return MapImage(occupancy=np.ascontiguousarray(p[::-1]), resolution=res, origin=org)


def _number(value) -> float:
    """A YAML number as a float; ValueError for anything else (a boolean, text, a list)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"not a number: {value!r}")
    return float(value)
