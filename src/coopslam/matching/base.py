"""The scan-matcher interface. Every matcher takes an initial robot pose, the scan's endpoints in the
base frame and a map, and returns the matched pose, its score and whether it converged.

The matchers run as numba kernels, one module each (:mod:`coopslam.kernels.plicp`, :mod:`~coopslam.kernels.icp`,
:mod:`~coopslam.kernels.hillclimb`) behind :mod:`coopslam.kernels.match`; the class here holds their settings
(validated once in :class:`~coopslam.config.MatcherConfig`), packed into the kernels' parameter vector
(:class:`~coopslam.kernels.params.MatchParams`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import MapConfig, MatcherConfig
from ..kernels.match import KIND_CODES, match_all, match_one, match_scans
from ..kernels.params import MatchParams
from ..kernels.plicp import plicp_information

__all__ = ["MatchResult", "BatchMatch", "ScanMatcher", "make_matcher"]


@dataclass(frozen=True)
class MatchResult:
    pose: np.ndarray  # float64 (3,)
    score: float  # GMapping score at the pose
    loglik: float  # log-likelihood at the pose (the particle weight update)
    converged: bool
    iterations: int  # iterations (icp/plicp) or score evaluations (hillclimb)
    used_match: bool  # False: too little structure, the initial pose was kept


@dataclass(frozen=True)
class BatchMatch:
    """Results of matching one scan for every particle, arrays of length N."""

    poses: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    used_match: np.ndarray
    score: np.ndarray
    loglik: np.ndarray
    n_matched: np.ndarray


class ScanMatcher:
    """A matcher of the kind named in ``config.kind`` ("hillclimb", "icp" or "plicp")."""

    def __init__(self, config: MatcherConfig, map_config: MapConfig):
        self.config = config
        self.kind = config.kind
        self.code = KIND_CODES[config.kind]
        res = map_config.resolution
        packed = MatchParams(
            occ=map_config.occupied_logodds,
            max_iterations=config.max_iterations,
            search_radius_cells=max(1, int(np.ceil(config.search_radius / res - 1e-9))),
            final_radius_cells=max(1, int(np.ceil(config.final_radius / res - 1e-9))),
            max_distance=config.max_distance,
            trim_fraction=config.trim_fraction,
            epsilon_xy=config.epsilon_xy,
            epsilon_theta=config.epsilon_theta,
            min_correspondences=config.min_correspondences,
            prior_xy=config.prior_weight_xy,
            prior_theta=config.prior_weight_theta,
            kernel=config.kernel_size,
            score_sigma=config.score_sigma,
            likelihood_sigma=config.likelihood_sigma,
            null_likelihood=config.null_likelihood,
            step=config.likelihood_skip + 1,
            free_check=float(config.free_cell == "beam"),
            linear_step=config.linear_step,
            angular_step=config.angular_step,
            refinements=config.refinements,
            minimum_score=config.minimum_score,
            coarse_refinements=config.coarse_refinements,
            coarse_max_shift=config.coarse_max_shift,
            line_extension=config.line_extension,
            line_points=config.line_points,
            line_window=config.line_window,
        )
        self.params = np.array([float(v) for v in packed])  # float64, in MatchParams' order

    def match(self, tables_k: np.ndarray, data: np.ndarray, geom: np.ndarray, pose: np.ndarray,
              sensor: np.ndarray, pts: np.ndarray) -> MatchResult:
        """Match against one map (its table ``tables_k`` over the shared tile pool)."""
        p, it, conv, ok, sc, ll, _ = match_one(self.code, tables_k, data, geom, np.asarray(pose, dtype=np.float64),
                                               sensor, pts, self.params)
        return MatchResult(pose=p, score=float(sc), loglik=float(ll), converged=bool(conv), iterations=int(it),
                           used_match=bool(ok))

    def match_all(self, tables: np.ndarray, data: np.ndarray, geom: np.ndarray, poses: np.ndarray,
                  sensor: np.ndarray, pts: np.ndarray, priors: np.ndarray | None = None) -> BatchMatch:
        """Match every particle k against its own map ``tables[k]`` from ``poses[k]`` (in parallel);
        ``priors[k]`` is where the PL-ICP prior holds it (default: ``poses[k]``)."""
        poses = np.ascontiguousarray(poses, dtype=np.float64)
        priors = poses if priors is None else np.ascontiguousarray(priors, dtype=np.float64)
        return BatchMatch(*match_all(self.code, tables, data, geom, poses, sensor, pts, self.params, priors))

    def match_scans(self, tables_k: np.ndarray, data: np.ndarray, geom: np.ndarray, poses: np.ndarray,
                    sensors: np.ndarray, pts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Match many scans against one map (in parallel): scan i's endpoints ``pts[i]`` (m_i, 2), its laser
        ``sensors[i]``, from ``poses[i]`` (the prior there too). Returns the poses (n, 3) and which matched."""
        starts = np.r_[0, np.cumsum([len(p) for p in pts])].astype(np.int64)
        flat = np.ascontiguousarray(np.concatenate(pts) if pts else np.zeros((0, 2)), dtype=np.float64)
        return match_scans(self.code, tables_k, data, geom, np.ascontiguousarray(poses, dtype=np.float64),
                           np.ascontiguousarray(sensors, dtype=np.float64), flat, starts, self.params)

    def information(self, tables_k: np.ndarray, data: np.ndarray, geom: np.ndarray, pose: np.ndarray,
                    pts: np.ndarray) -> np.ndarray:
        """PL-ICP's information (J^T J + prior, per unit residual variance) about ``pose`` in one map (its
        table ``tables_k``): float64 (3, 3) (:func:`~coopslam.kernels.plicp.plicp_information`)."""
        if self.kind != "plicp":
            raise ValueError(f"the match information is PL-ICP's; this matcher is {self.kind}")
        return plicp_information(tables_k, data, geom, np.asarray(pose, dtype=np.float64), pts, self.params)


def make_matcher(config: MatcherConfig, map_config: MapConfig) -> ScanMatcher:
    return ScanMatcher(config, map_config)
