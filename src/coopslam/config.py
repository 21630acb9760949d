"""Configuration: one immutable, validated section per component, gathered in :class:`Config`.

Unknown keys are rejected; values are checked once here, so the components can trust them.
``preset("gmapping")`` is GMapping's own parameter set (the ROS ``slam_gmapping`` defaults: 30
particles, updates every 1 m / 0.5 rad, srr/srt/str/stt 0.1/0.2/0.1/0.2, sigma 0.05, lsigma 0.075,
ogain 3, kernel 1, steps 0.05, 5 refinements, resampling below Neff/N = 0.5, poses between processed
scans by odometry) and its code's behaviour (hits-only particle maps, no free-cell test in its
likelihood, its CARMEN beam angles, hit/visit counting for the written map); ``preset("improved")``
is ours: PL-ICP matching, classified resampling, and the scans between processed ones scan-matched
against the best particle's map.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ConfigError

__all__ = [
    "MotionConfig",
    "MapConfig",
    "MatcherConfig",
    "ResamplerConfig",
    "BackendConfig",
    "FilterConfig",
    "InputConfig",
    "Config",
    "preset",
    "load_config",
    "PRESETS",
]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MotionConfig(_Section):
    """Odometry motion model noise (GMapping's ``drawFromMotion``), standard deviations per unit motion.

    GMapping names: srr = trans_from_trans, str = trans_from_rot, srt = rot_from_trans, stt = rot_from_rot,
    as its code uses them (its documentation swaps the middle two).
    """

    trans_from_trans: float = Field(0.1, ge=0)  # m of translation noise per m travelled
    trans_from_rot: float = Field(0.1, ge=0)  # m of translation noise per rad turned
    rot_from_trans: float = Field(0.2, ge=0)  # rad of heading noise per m travelled
    rot_from_rot: float = Field(0.2, ge=0)  # rad of heading noise per rad turned
    lateral_factor: float = Field(0.3, ge=0)  # GMapping's sxy = 0.3 * srr (cross-coupling)
    # noise of laser-odometry increments (--odometry laser), as a fraction of the above. The laser
    # odometry's errors are small but heavy-tailed (a slip along a corridor); of 0.5 / 1 / 2 / 3 / 4, 2
    # maps Intel best (docs/RESULTS.md, "Laser odometry")
    laser_scale: float = Field(2.0, ge=0)


class MapConfig(_Section):
    resolution: float = Field(0.05, gt=0.0, le=1.0)  # metres per cell
    tile_size: int = Field(16, ge=4, le=256)  # cells per tile side (copy-on-write unit)
    l_occ: float = 0.85  # log-odds added to a hit cell
    l_free: float = -0.4  # log-odds added to a traversed cell
    l_min: float = -2.0
    l_max: float = 3.5
    # free space of a hit beam ends short of its endpoint by margin * (1 / sin(incidence) - 1): grazing
    # beams do not clear the surface they run along (coopslam.kernels.grid.insert_scan)
    free_margin: float = Field(0.0, ge=0.0, le=1.0)
    # the filter's maps clear free space along every beam; False: they hold the hits alone, as GMapping's
    # particle maps do (its ROS node turns the matcher's generateMap off): a cell once hit stays occupied
    # for matching, and the written map is drawn again from the trajectory (docs/RESULTS.md, "GMapping
    # fidelity")
    filter_free_space: bool = True
    occupied_logodds: float = 0.0  # a cell with log-odds above this counts as occupied for matching
    export_occupied: float = 0.65  # probability thresholds for the exported map
    export_free: float = 0.196
    # The exported map (map.pgm) is drawn again from the best particle's trajectory when these differ
    # from the filter's own map settings: its cell size (None: resolution) and its free_margin (the
    # faces a person measures in it keep the cells that grazing beams would clear; the filter's
    # matching does better without). See coopslam.mapping.render.render_map.
    export_resolution: float | None = Field(None, gt=0.0, le=1.0)
    export_free_margin: float = Field(0.03, ge=0.0, le=1.0)
    # ... and its log-odds for a traversed cell (None: l_free). With l_free's -0.4 against l_occ's 0.85
    # the cell just in front of a surface, which the range noise's short beams hit and the longer ones
    # cross, comes out occupied: every face is drawn towards the laser that saw it (about 7 mm for 2 cm
    # noise at 2.5 cm cells, and a hen house's length reads 1 cm short from ground-truth poses); at -0.6
    # (coopslam.sim.params.MAP_FREE_LOGODDS, the hen-house measuring setting) the faces sit where they
    # are. Not the default: it also clears more of a wire-mesh face, and at 5 cm cells the aisles read
    # wider (docs/RESULTS.md, "`map.export_l_free`")
    export_l_free: float | None = Field(None, lt=0.0)
    # how the exported map is drawn: "logodds", with the log-odds above; "counts", GMapping's (its ROS node's
    # published map): every beam counts a visit in each cell it crosses and a hit in its endpoint's, a cell
    # is occupied where hits / visits > export_hit_ratio (its occ_thresh), free where visited otherwise
    # (the free margin and export_l_free do not apply)
    export_model: Literal["logodds", "counts"] = "logodds"
    export_hit_ratio: float = Field(0.25, gt=0.0, lt=1.0)

    @property
    def export_free_logodds(self) -> float:
        """The exported map's log-odds for a traversed cell: ``export_l_free``, or ``l_free``."""
        return self.l_free if self.export_l_free is None else self.export_l_free

    @property
    def export_cell_size(self) -> float:
        """The exported map's cell size: ``export_resolution``, or the filter's ``resolution``."""
        return self.resolution if self.export_resolution is None else self.export_resolution

    @model_validator(mode="after")
    def _check(self) -> "MapConfig":
        if self.tile_size & (self.tile_size - 1):
            raise ValueError("tile_size must be a power of two")
        if not self.l_free < 0 < self.l_occ:
            raise ValueError("need l_free < 0 < l_occ")
        if not self.l_min < self.occupied_logodds < self.l_max:
            raise ValueError("need l_min < occupied_logodds < l_max")
        return self


class MatcherConfig(_Section):
    kind: Literal["hillclimb", "icp", "plicp"] = "plicp"
    # endpoints thinned to the first one per square voxel this wide (m) before matching and weighting, as
    # kiss-icp does (None: all). Without it the dense near-range hits (a post beside the robot gets
    # dozens) outweigh the far scene and pull the match; with it every surface counts by its extent
    voxel: float | None = Field(None, gt=0)
    # likelihood (weighting and hillclimb score): GMapping's sigma, lsigma, kernelSize, lskip
    score_sigma: float = Field(0.05, gt=0)  # GMapping 'sigma': score term exp(-d^2 / score_sigma)
    likelihood_sigma: float = Field(0.075, gt=0)  # GMapping 'lsigma': log-likelihood -d^2 / likelihood_sigma
    null_likelihood: float = -0.5  # GMapping nullLikelihood: log term for a beam with no match (/ lsigma)
    kernel_size: int = Field(1, ge=0, le=5)  # cells searched around each endpoint for scoring
    likelihood_skip: int = Field(0, ge=0)  # use every (skip+1)-th beam
    # which occupied cells near an endpoint count for it: "beam", those whose neighbour about 1.4 cells
    # back towards the laser is not occupied (a wall's near face, not its back); "none", any, as GMapping's
    # code runs: its neighbour's index is computed as if an offset were a world point, lands about half the
    # map away in cells never visited, and the test always passes (docs/RESULTS.md, "GMapping fidelity")
    free_cell: Literal["beam", "none"] = "beam"
    # hillclimb
    linear_step: float = Field(0.05, gt=0)
    angular_step: float = Field(0.05, gt=0)
    refinements: int = Field(5, ge=1)
    minimum_score: float = Field(0.0, ge=0)  # below it the odometry pose is kept
    # icp / plicp
    max_iterations: int = Field(30, ge=1)
    search_radius: float = Field(0.30, gt=0)  # m, correspondence search radius in the first iterations
    final_radius: float = Field(0.10, gt=0)  # m, radius once close
    max_distance: float = Field(0.20, gt=0)  # m, residuals above are outliers
    trim_fraction: float = Field(0.1, ge=0, lt=0.9)  # worst inlier fraction dropped each iteration
    epsilon_xy: float = Field(1e-4, gt=0)  # m: converged when a step moves less
    epsilon_theta: float = Field(1e-4, gt=0)  # rad
    min_correspondences: int = Field(20, ge=3)
    coarse_refinements: int = Field(0, ge=0, le=10)  # plicp: hill-climbing halvings before PL-ICP (0: none)
    coarse_max_shift: float = Field(0.2, gt=0)  # m: the coarse search moves the pose at most this far
    # plicp: a point must project onto the segment between its two map points (the span of the means a
    # fitted line runs through) or at most this many cells beyond its ends (past the end of a mapped
    # surface the line is a guess); in every iteration
    line_extension: float = Field(1000.0, ge=0.0)
    # plicp: the line of a correspondence: 2 is Censi's, through the two nearest cell means; more fits the
    # line to that many nearest means (a surface two cells thick, like a wire-mesh face, then gives a
    # line along it, where the two nearest may lie across it and pull the scan along the aisle)
    line_points: int = Field(2, ge=2, le=8)
    # plicp, with line_points > 2: once the match is close (the search radius down to final_radius), the
    # line is instead fitted to every occupied cell mean within this many cells of the nearest one, each
    # weighted by its hits, where those lie along a line (elsewhere, before, and with 0, the line_points
    # nearest, unweighted)
    line_window: int = Field(0, ge=0, le=4)
    # pull towards the noise-free odometry prediction, in units of one correspondence's information; holds
    # the directions a scan does not constrain (a featureless aisle) at the odometry
    prior_weight_xy: float = Field(0.0, ge=0)
    prior_weight_theta: float = Field(0.0, ge=0)  # (information, 1/rad^2)


class ResamplerConfig(_Section):
    kind: Literal["systematic", "classified"] = "classified"
    neff_threshold: float = Field(0.5, gt=0, le=1.0)  # resample when Neff < threshold * N
    neff_gate: bool = True  # classified: resample only when the Neff test fires (on by default)
    high: float = Field(2.0, gt=0)  # classified: w >= high/N is a high-weight particle
    low: float = Field(0.5, ge=0)  # classified: w < low/N is dropped

    @model_validator(mode="after")
    def _check(self) -> "ResamplerConfig":
        if not self.low < self.high:
            raise ValueError("need low < high")
        return self


class FilterConfig(_Section):
    particles: int = Field(30, ge=1, le=10000)
    linear_update: float = Field(1.0, ge=0)  # m travelled before a scan is processed
    angular_update: float = Field(0.5, ge=0)  # rad turned before a scan is processed
    temporal_update: float = Field(-1.0)  # s; <= 0 disables
    obs_gain: float = Field(3.0, gt=0)  # GMapping ogain: weights = exp((l - lmax) / (obs_gain * N))
    seed: int = 0
    # poses of the scans between processed ones: "odometry" carries the last processed pose forward by
    # odometry (GMapping); "matched" also scan-matches each of them against the best particle's map
    fill: Literal["odometry", "matched"] = "odometry"
    # then spread the gap between the carried-forward pose and the next processed pose over the scans
    # between, in proportion to the distance travelled (a smoother for the trajectory; the map is the same)
    fill_smoothing: bool = False
    # a tracked scan's match is rejected (the prediction kept) if it moves the pose farther than this
    track_gate_xy: float = Field(0.15, gt=0)  # m
    track_gate_theta: float = Field(0.1, gt=0)  # rad
    laser_search_radius: float = Field(0.6, gt=0)  # m: laser odometry's gate: a match farther from its guess is rejected
    # laser odometry's correlative window search before PL-ICP, half widths around its guess (both 0: none)
    laser_window_xy: float = Field(0.2, ge=0, le=2.0)  # m
    laser_window_theta: float = Field(0.4, ge=0, le=3.14)  # rad


class BackendConfig(_Section):
    """The back end (:mod:`coopslam.posegraph`): a pose graph over the processed scans that closes the
    loops the filter missed, and every scan located again in the final map.

    Nodes are the processed scans, tied in sequence by the filter's steps between them; groups of
    ``submap_nodes`` consecutive scans are drawn into submaps; each new node is searched in the earlier
    submaps near it (branch and bound over a wide window, PL-ICP, confirmation by a second match:
    :mod:`coopslam.posegraph.loops`); the graph is solved every ``optimize_every`` nodes once new
    loops are in, and at the end, robustly (:mod:`coopslam.posegraph.graph`). Measured in
    docs/RESULTS.md, "Loop closure"."""

    enabled: bool = False
    submap_nodes: int = Field(10, ge=2)  # consecutive processed scans per submap
    # the filter's step between two processed scans, its standard deviations: along, across, heading (rad),
    # as measured against simulated hen-house truth (bench/graph_edges.py)
    step_sigma: tuple[float, float, float] = (0.01, 0.005, 0.005)
    loops: bool = True  # search for loop closures (False: the graph holds only the filter's steps)
    loop_radius: float = Field(15.0, gt=0)  # m: submaps whose centre lies within this of the node's estimate
    loop_min_gap_nodes: int = Field(20, ge=1)  # ... and whose scans lie at least this many nodes back
    loop_candidates: int = Field(3, ge=1)  # at most this many submaps searched per node, nearest first
    # the search window's half width: (at least, per metre along the graph between the two, at most)
    loop_window_xy: tuple[float, float, float] = (1.0, 0.05, 5.0)  # m, m/m, m
    loop_window_theta: tuple[float, float, float] = (0.1745, 0.005236, 0.5236)  # rad: 10 deg + 0.3 deg/m, 30 deg
    loop_min_score: float = Field(0.6, gt=0, le=1)  # the search's best pose must score this (mean likelihood)
    loop_confirm_nodes: int = Field(40, ge=1)  # a match is confirmed by another of a scan at most this far
    loop_degenerate_ratio: float = Field(0.25, ge=0, lt=1)  # weaker directions of a match are left free
    loop_sigma: float = Field(0.02, gt=0)  # m: the most a loop match claims in its strongest direction
    match_sigma: float = Field(0.05, gt=0)  # m: a PL-ICP pair's residual, scales a match's J^T J to information
    search_resolution: float = Field(0.1, gt=0)  # m: cell of the search's likelihood grid
    search_sigma: float = Field(0.15, gt=0)  # m: its blur
    search_range: float = Field(10.0, gt=0)  # m: endpoints searched with (the heading step follows from it)
    search_radius: float = Field(25.0, gt=0)  # m: a submap's search grid holds its cells within this of its centre
    search_depth: int = Field(5, ge=0, le=10)  # levels of the branch and bound's pyramid
    optimize_every: int = Field(10, ge=1)  # nodes between solutions of the graph while mapping
    robust_chi2: float = Field(9.0, gt=0)  # a loop edge above this chi-square at the solution is an outlier
    iterations: int = Field(15, ge=1)  # Gauss-Newton steps per graduation step
    # every scan located again (PL-ICP, the filter's matcher) in the map drawn from the processed scans'
    # final poses, within the filter's track gates
    relocate: bool = True

    @model_validator(mode="after")
    def _check(self) -> "BackendConfig":
        if min(self.step_sigma) <= 0:
            raise ValueError("step_sigma must be positive")
        for name in ("loop_window_xy", "loop_window_theta"):
            lo, rate, hi = getattr(self, name)
            if not (0 < lo <= hi and rate >= 0):
                raise ValueError(f"{name} must be (at least > 0, per metre >= 0, at most >= at least)")
        return self


class InputConfig(_Section):
    max_range: float | None = Field(None, gt=0)  # beams at or beyond are no-hits (None: from the log)
    usable_range: float | None = Field(None, gt=0)  # beams beyond are clipped: free space only
    # beams with no return (at the maximum range, or +inf) clear free space this far (None: ignored, as
    # GMapping does); for a sensor that reports "nothing in range" reliably, e.g. a Mid-360 down an aisle
    no_return_free: float | None = Field(None, gt=0)
    # CARMEN FLASER beams over 180 degrees: "n-1", "n" or "gmapping" (coopslam.datasets.carmen)
    flaser_fov_steps: Literal["n-1", "n", "gmapping"] = "n-1"
    odometry: Literal["wheel", "laser", "auto"] = "auto"


class Config(_Section):
    preset: str = "improved"
    input: InputConfig = InputConfig()
    filter: FilterConfig = FilterConfig()
    motion: MotionConfig = MotionConfig()
    map: MapConfig = MapConfig()
    matcher: MatcherConfig = MatcherConfig()
    resampler: ResamplerConfig = ResamplerConfig()
    backend: BackendConfig = BackendConfig()

    def updated(self, changes: dict) -> "Config":
        """A copy with nested ``{"section": {"key": value}}`` changes applied and validated."""
        data = self.model_dump()
        for section, values in changes.items():
            if isinstance(values, dict) and isinstance(data.get(section), dict):
                data[section].update(values)
            else:
                data[section] = values
        return _validate(data, "configuration")

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.model_dump(), sort_keys=False)


PRESETS: dict[str, dict] = {
    # GMapping (OpenSLAM C++ / ROS slam_gmapping defaults): hill-climbing matcher, systematic resampling,
    # and what its code does beyond its parameters: the particles' maps hold hits only (the ROS node turns
    # generateMap off), any occupied cell near an endpoint counts (its free-cell test never fails), FLASER
    # beams at GMapping's CARMEN angles, the written map by hit/visit counting (docs/RESULTS.md,
    # "GMapping fidelity")
    "gmapping": {
        "preset": "gmapping",
        "input": {"flaser_fov_steps": "gmapping"},
        "matcher": {"kind": "hillclimb", "free_cell": "none"},
        "resampler": {"kind": "systematic"},
        "map": {"filter_free_space": False, "export_model": "counts"},
    },
    # Ours: point-to-line ICP matching and classified resampling. PL-ICP matches a voxel-thinned scan
    # (5 cm) against lines fitted to the 5 nearest cell means, and once close to the hit-weighted line
    # of a 5 x 5 window of cells (line_window 2); a point must project onto the mapped part of its line,
    # at most one cell past its ends (line_extension 1): past the end of a mapped surface the line is a
    # guess, and matching to it bends the aisles of the randomly placed hen house. With the limit all of
    # its seeds 0-5 map (the window alone: 5), and ACES's median is 0.086 m (the window alone: 0.138
    # m); it breaks one of three filter seeds of the 2 Hz 3D bench bag (docs/RESULTS.md, "a line only
    # where the map has its surface").
    "improved": {
        "preset": "improved",
        "matcher": {"kind": "plicp", "coarse_refinements": 3, "prior_weight_xy": 3.0, "prior_weight_theta": 1.0,
                    "voxel": 0.05, "line_points": 5, "line_window": 2, "line_extension": 1.0},
        "resampler": {"kind": "classified"},
        "filter": {"fill": "matched", "fill_smoothing": True},
        # and the loop-closing back end (off: --no-loops, the paper's method alone; docs/RESULTS.md,
        # "Loop closure")
        "backend": {"enabled": True},
    },
}


def _validate(data: dict, where: str) -> Config:
    try:
        return Config.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise ConfigError(f"{where}: {loc}: {first['msg']}") from err


def preset(name: str) -> Config:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (choose from {', '.join(PRESETS)})")
    return Config().updated(PRESETS[name])


def load_config(path: str | Path) -> Config:
    """Read a YAML written by :meth:`Config.to_yaml` (or any subset of it, on top of its preset)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file") from err
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"{path}: not a YAML file: {err}") from err
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections")
    base = preset(str(data.get("preset", "improved")))
    try:
        return base.updated(data)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}".replace("configuration: ", "")) from err
