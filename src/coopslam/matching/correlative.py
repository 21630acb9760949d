"""A wide-window correlative matcher for loop closure: branch and bound over one submap's grid.

Built once per submap (the max-pooled pyramid costs O(area x depth)), then matched against any number of
scans. A match searches every pose of a window of metres and tens of degrees around a centre pose and
returns exactly the best of them (the exhaustive search's optimum, see
:mod:`coopslam.kernels.branchbound`), at a fraction of its cost. Translations step by whole cells of
the grid, headings by the angle that moves the scan's farthest endpoint by about one cell; a local
matcher (PL-ICP) refines the result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.branchbound import angular_step, branch_bound_search, heading_offsets, pooled_grids
from ..kernels.correlative import likelihood_grid

__all__ = ["CorrelativeMatch", "FastCorrelativeMatcher"]


@dataclass(frozen=True)
class CorrelativeMatch:
    pose: np.ndarray  # float64 (3,), heading in (-pi, pi]
    score: float  # mean likelihood under the endpoints at the pose, in [0, 1]
    nodes: int  # blocks and poses scored by the branch and bound
    rival: bool = False  # a pose as far as asked from it scores nearly as high (see match's ``unique``)


class FastCorrelativeMatcher:
    """Branch-and-bound correlative matching against one likelihood grid.

    likelihood: float64 (H, W), values in [0, 1], row = y cell, column = x cell; origin: the world (x, y)
    of the lower-left corner of cell (0, 0); resolution: metres per cell; depth: levels of max pooling
    above the grid (blocks of up to 2^depth cells a side; 7 is Cartographer's choice for 5 cm cells);
    dtype: of the pyramid (float32: half the memory of float64, scores rounded to it).
    """

    def __init__(self, likelihood: np.ndarray, origin, resolution: float, depth: int = 7, dtype=np.float64):
        if depth < 0:
            raise ValueError("depth must be at least 0")
        grid = np.ascontiguousarray(likelihood, dtype=dtype)
        if grid.ndim != 2:
            raise ValueError("the likelihood grid must be 2-D")
        self.origin = np.ascontiguousarray(origin, dtype=np.float64).reshape(2)
        self.resolution = float(resolution)
        self.depth = int(depth)
        self.shape = grid.shape
        self.pyramid = pooled_grids(grid, self.depth)

    @classmethod
    def from_occupancy(cls, occupied: np.ndarray, origin, resolution: float, sigma: float = 0.1,
                       depth: int = 7, dtype=np.float64) -> FastCorrelativeMatcher:
        """From a boolean (H, W) occupancy mask, blurred by :func:`~coopslam.kernels.correlative.likelihood_grid`
        with a Gaussian of ``sigma`` metres cut at 3 sigma."""
        sig = float(sigma) / float(resolution)
        grid = likelihood_grid(np.ascontiguousarray(occupied, dtype=np.bool_), int(np.ceil(3.0 * sig)), sig)
        return cls(grid, origin, resolution, depth, dtype)

    def headings(self, points: np.ndarray, angular_window_rad: float, step_range: float | None = None) -> np.ndarray:
        """The heading offsets searched for these endpoints: over ±``angular_window_rad``, spaced so that
        the farthest endpoint moves by at most about one cell; with ``step_range`` (m), an endpoint at
        most that far out does (farther ones by more: far endpoints add what they see, not finer headings)."""
        r = float(np.hypot(points[:, 0], points[:, 1]).max()) if len(points) else 0.0
        if step_range is not None:
            r = min(r, float(step_range))
        return heading_offsets(float(angular_window_rad), angular_step(r, self.resolution))

    def match(self, points: np.ndarray, centre_pose, linear_window_m: float, angular_window_rad: float,
              min_score: float = 0.0, unique: tuple[float, float] | None = None,
              step_range: float | None = None) -> CorrelativeMatch | None:
        """The best pose within ±``linear_window_m`` (in x and in y, whole cells) and
        ±``angular_window_rad`` of ``centre_pose`` for the endpoints ``points`` (float64 (m, 2), base
        frame), or None when no pose scores at least ``min_score``. ``unique``: (ratio, radius m): the
        match says whether a rival pose, at any heading and farther than radius from it (in whole
        cells), scores at least ratio times its score (a second peak: a place that merely looks alike);
        ``step_range``: see :meth:`headings`."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        centre = np.ascontiguousarray(centre_pose, dtype=np.float64).reshape(3)
        half = int(np.ceil(float(linear_window_m) / self.resolution - 1e-9))
        thetas = self.headings(pts, angular_window_rad, step_range)
        ratio, r2 = 0.0, 0
        if unique is not None:
            ratio, radius = float(unique[0]), float(unique[1])
            r2 = int(np.floor((radius / self.resolution) ** 2))
        pose, score, nodes, rival = branch_bound_search(self.pyramid, self.origin, self.resolution, pts, centre, half,
                                                        half, thetas, float(min_score), ratio, r2)
        if not np.isfinite(score):
            return None
        pose[2] = np.pi - (np.pi - pose[2]) % (2.0 * np.pi)
        return CorrelativeMatch(pose=pose, score=float(score), nodes=int(nodes), rival=bool(rival))
