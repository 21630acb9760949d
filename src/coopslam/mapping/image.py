"""An occupancy map as arrays: probabilities of occupancy on a regular grid placed in the world.

Row 0 is the *bottom* of the map (smallest y), column 0 the smallest x. The trinary thresholds are
``map_server``'s standard ones, so a map drawn here and one read back from its files agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MapImage", "OCCUPIED_THRESH", "FREE_THRESH"]

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


@dataclass(frozen=True, eq=False)
class MapImage:
    """An occupancy map as arrays.

    occupancy: float64 (H, W), probability of occupancy in [0, 1], NaN where unknown; row 0 = min y.
    resolution: metres per cell. origin: world pose (x, y, yaw) of the lower-left corner of cell (0, 0).
    """

    occupancy: np.ndarray
    resolution: float
    origin: tuple[float, float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupancy.shape  # type: ignore[return-value]

    def trinary(self, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH) -> np.ndarray:
        """int8 (H, W): 1 occupied, 0 free, -1 unknown."""
        p = self.occupancy
        out = np.full(p.shape, -1, dtype=np.int8)
        with np.errstate(invalid="ignore"):
            out[p > occupied_thresh] = 1
            out[p < free_thresh] = 0
        return out

    def world_to_cell(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Continuous cell coordinates (column, row) of world points; cell centres are at integer + 0.5."""
        return (np.asarray(x) - self.origin[0]) / self.resolution, (np.asarray(y) - self.origin[1]) / self.resolution
