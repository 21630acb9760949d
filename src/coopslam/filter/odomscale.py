"""The wheel odometry's scale, learnt from the filter's matches while mapping.

Along a corridor whose far end is beyond the laser's reach, or an aisle between wire mesh, a scan
holds the robot only weakly along its way, and the filter follows its odometry's prediction there: a
wheel odometry that reads 2 % long stretches that stretch of the map by 2 %, and no loop sees it (both
passes agree). Where the scans do hold the robot (rooms, a corridor with its end wall in reach, the
turns), the best particle's matched steps measure how far it really went. Their ratio to the
odometry's distance, over straight steps, is the odometry's scale; the odometry's translation is
multiplied by it from then on, so that the prediction, and the matcher's prior with it, are right
where the scans say little. Where they say nothing, the matched step is the prediction itself, and
the estimate stays where it is.
"""

from __future__ import annotations

import numpy as np

from ..se2 import compose, relative

__all__ = ["OdometryScale"]

MIN_STEP = 0.2  # m: a shorter step between processed scans says little about a scale
MAX_TURN = 0.1  # rad: a turning step's distance depends on where the turn's centre lies
MIN_DISTANCE = 5.0  # m of straight steps before the estimate is used
MAX_ERROR = 0.05  # the scale is kept within 1 +- this: a larger error is a fault, not a calibration


class OdometryScale:
    """Learns the scale (:meth:`learn`, at each processed scan) and applies it to the raw odometry
    stream (:meth:`apply`, at every scan)."""

    def __init__(self):
        self.scale = 1.0
        self.matched_m = 0.0  # the matched steps' travel along the odometry's, summed
        self.distance_m = 0.0  # the odometry's travel over the same steps
        self._raw: np.ndarray | None = None  # the last raw odometry pose
        self._corrected: np.ndarray | None = None  # ... and its corrected one

    def apply(self, raw: np.ndarray) -> np.ndarray:
        """The odometry pose ``raw`` (x, y, theta) corrected: the odometry's steps since the first pose,
        each step's translation times the scale as it stood then."""
        raw = np.asarray(raw, dtype=np.float64)
        if self._raw is None:
            self._corrected = raw.copy()
        else:
            step = relative(self._raw, raw)
            step[:2] *= self.scale
            self._corrected = compose(self._corrected, step)
        self._raw = raw.copy()
        return self._corrected.copy()

    def learn(self, raw_from: np.ndarray, raw_to: np.ndarray, matched_from: np.ndarray, matched_to: np.ndarray) -> None:
        """One step between processed scans: its raw odometry poses and the best particle's matched poses."""
        odo = relative(raw_from, raw_to)
        dist = float(np.hypot(odo[0], odo[1]))
        if dist < MIN_STEP or abs(odo[2]) > MAX_TURN:
            return
        m = relative(matched_from, matched_to)
        # the matched step along the odometry's direction: its sideways jitter is no distance travelled
        self.matched_m += float(m[0] * odo[0] + m[1] * odo[1]) / dist
        self.distance_m += dist
        if self.distance_m >= MIN_DISTANCE:
            self.scale = float(np.clip(self.matched_m / self.distance_m, 1.0 - MAX_ERROR, 1.0 + MAX_ERROR))

    def as_dict(self) -> dict:
        return {"scale": self.scale, "learnt_over_m": self.distance_m}
