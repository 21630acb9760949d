"""Configuration: one immutable, validated section per component, gathered in :class:`Config`.

Unknown keys are rejected; values are checked once here, so the components can trust them. Types are
strict (:func:`_validate`): ``particles: true`` or ``particles: "30"`` is refused, not read as 1 or 30,
and no number may be NaN or infinite.
``preset("gmapping")`` is GMapping's own parameter set (the ROS ``slam_gmapping`` defaults: 30
particles, updates every 1 m / 0.5 rad, srr/srt/str/stt 0.1/0.2/0.1/0.2, sigma 0.05, lsigma 0.075,
ogain 3, kernel 1, steps 0.05, 5 refinements, resampling below Neff/N = 0.5, poses between processed
scans by odometry) and its code's behaviour (hits-only particle maps, no free-cell test in its
likelihood, its CARMEN beam angles, hit/visit counting for the written map); ``preset("improved")``
is ours: PL-ICP matching, classified resampling, and the scans between processed ones scan-matched
against the best particle's map.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ConfigError, InputError
from .yamlfile import read_yaml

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
    "strict_json",
    "PRESETS",
    "MIN_RESOLUTION",
]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class MotionConfig(_Section):
    """Odometry motion model noise (GMapping's ``drawFromMotion``), standard deviations per unit motion.

    GMapping names: srr = trans_from_trans, str = trans_from_rot, srt = rot_from_trans, stt = rot_from_rot,
    as its code uses them (its documentation swaps the middle two).
    """

    trans_from_trans: float = Field(0.1, ge=0, description="translation noise per metre travelled, m/m (GMapping srr)")
    trans_from_rot: float = Field(0.1, ge=0, description="translation noise per radian turned, m/rad (GMapping str)")
    rot_from_trans: float = Field(0.2, ge=0, description="heading noise per metre travelled, rad/m (GMapping srt)")
    rot_from_rot: float = Field(0.2, ge=0, description="heading noise per radian turned, rad/rad (GMapping stt)")
    lateral_factor: float = Field(
        0.3, ge=0, description="sideways noise as a fraction of the translation noise (GMapping's sxy = 0.3 srr)"
    )
    # noise of laser-odometry increments (--odometry laser), as a fraction of the above. The laser
    # odometry's errors are small but heavy-tailed (a slip along a corridor); of 0.5 / 1 / 2 / 3 / 4, 2
    # maps Intel best (docs/RESULTS.md, "Laser odometry")
    laser_scale: float = Field(2.0, ge=0, description="noise of laser-odometry increments, as a multiple of the above")


# the finest map cell, m: finer than any scanner's range noise (1-3 cm), and each halving of the cell
# quadruples the memory of a map (a 10 m hen house at 0.1 mm asked for 4 GB)
MIN_RESOLUTION = 0.005


class MapConfig(_Section):
    resolution: float = Field(0.05, ge=MIN_RESOLUTION, le=1.0, description="cell size of the filter's maps, m")
    tile_size: int = Field(
        16, ge=4, le=256, description="cells per tile side: the copy-on-write unit particles share (a power of two)"
    )
    l_occ: float = Field(0.85, description="log-odds added to a cell a beam ends in")
    l_free: float = Field(-0.4, description="log-odds added to a cell a beam crosses")
    l_min: float = Field(-2.0, description="lower clamp of a cell's log-odds")
    l_max: float = Field(3.5, description="upper clamp of a cell's log-odds")
    # free space of a hit beam ends short of its endpoint by margin * (1 / sin(incidence) - 1): grazing
    # beams do not clear the surface they run along (coopslam.kernels.grid.insert_scan)
    free_margin: float = Field(
        0.0, ge=0.0, le=1.0,
        description="a hit beam's free space ends this far (m) times (1/sin(incidence) - 1) short of its end",
    )
    # False: the filter's maps hold the hits alone, as GMapping's particle maps do (its ROS node turns the
    # matcher's generateMap off): a cell once hit stays occupied for matching, and the written map is drawn
    # again from the trajectory (docs/RESULTS.md, "GMapping fidelity")
    filter_free_space: bool = Field(True, description="the filter's maps clear free space along every beam")
    occupied_logodds: float = Field(0.0, description="a cell with log-odds above this counts as occupied for matching")
    export_occupied: float = Field(
        0.65, description="a cell of the written map with probability above this is occupied"
    )
    export_free: float = Field(0.196, description="a cell of the written map with probability below this is free")
    # The exported map (map.pgm) is drawn again from the best particle's trajectory when these differ
    # from the filter's own map settings: its cell size (None: resolution) and its free_margin (the
    # faces a person measures in it keep the cells that grazing beams would clear; the filter's
    # matching does better without). See coopslam.mapping.render.render_map.
    export_resolution: float | None = Field(
        None, ge=MIN_RESOLUTION, le=1.0,
        description="cell size of the written map, m, drawn again from the best trajectory (null: resolution)",
    )
    export_free_margin: float = Field(0.03, ge=0.0, le=1.0, description="free_margin of the written map, m")
    # ... and its log-odds for a traversed cell (None: l_free). With l_free's -0.4 against l_occ's 0.85
    # the cell just in front of a surface, which the range noise's short beams hit and the longer ones
    # cross, comes out occupied: every face is drawn towards the laser that saw it (about 7 mm for 2 cm
    # noise at 2.5 cm cells, and a hen house's length reads 1 cm short from ground-truth poses); at -0.6
    # (coopslam.sim.params.MAP_FREE_LOGODDS, the hen-house measuring setting) the faces sit where they
    # are. Not the default: it also clears more of a wire-mesh face, and at 5 cm cells the aisles read
    # wider (docs/RESULTS.md, "`map.export_l_free`")
    export_l_free: float | None = Field(
        None, lt=0.0,
        description="log-odds of a crossed cell in the written map (null: l_free); -0.6 to measure a hen house",
    )
    # GMapping's counting (its ROS node's published map): every beam counts a visit in each cell it crosses
    # and a hit in its endpoint's; the free margin and export_l_free do not apply
    export_model: Literal["logodds", "counts"] = Field(
        "logodds", description="how the written map is drawn: logodds (the log-odds above) or counts (hits / visits)"
    )
    export_hit_ratio: float = Field(
        0.25, gt=0.0, lt=1.0, description="counts: a cell is occupied where hits / visits exceed this (occ_thresh)"
    )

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
    kind: Literal["hillclimb", "icp", "plicp"] = Field(
        "plicp", description="scan matcher: plicp (point-to-line ICP), icp (point-to-point), hillclimb (GMapping's)"
    )
    # endpoints thinned to the first one per square voxel this wide (m) before matching and weighting, as
    # kiss-icp does (None: all). Without it the dense near-range hits (a post beside the robot gets
    # dozens) outweigh the far scene and pull the match; with it every surface counts by its extent
    voxel: float | None = Field(
        None, gt=0,
        description="endpoints thinned to the first per square voxel this wide before matching, m (null: all)",
    )
    # likelihood (weighting and hillclimb score): GMapping's sigma, lsigma, kernelSize, lskip
    score_sigma: float = Field(0.05, gt=0, description="GMapping sigma: the score term exp(-d^2 / score_sigma), m")
    likelihood_sigma: float = Field(
        0.075, gt=0, description="GMapping lsigma: the log-likelihood term -d^2 / likelihood_sigma, m"
    )
    null_likelihood: float = Field(
        -0.5, description="GMapping nullLikelihood: the log term of a beam with no match (/ lsigma)"
    )
    kernel_size: int = Field(
        1, ge=0, le=5, description="GMapping kernelSize: cells searched around each endpoint when scoring"
    )
    likelihood_skip: int = Field(0, ge=0, description="GMapping lskip: score every (skip + 1)-th beam")
    # "beam": those whose neighbour about 1.4 cells back towards the laser is not occupied (a wall's near
    # face, not its back); "none", any, as GMapping's code runs: its neighbour's index is computed as if an
    # offset were a world point, lands about half the map away in cells never visited, and the test always
    # passes (docs/RESULTS.md, "GMapping fidelity")
    free_cell: Literal["beam", "none"] = Field(
        "beam", description="which occupied cells near an endpoint count for it: beam (a free-cell test) or none"
    )
    # hillclimb
    linear_step: float = Field(0.05, gt=0, description="hillclimb: first step in x and y, m (GMapping lstep)")
    angular_step: float = Field(0.05, gt=0, description="hillclimb: first step in heading, rad (GMapping astep)")
    refinements: int = Field(5, ge=1, description="hillclimb: step halvings (GMapping iterations)")
    minimum_score: float = Field(
        0.0, ge=0, description="a match scoring below this keeps the odometry pose (GMapping minimumScore)"
    )
    # icp / plicp
    max_iterations: int = Field(30, ge=1, description="icp, plicp: iterations at most")
    search_radius: float = Field(
        0.30, gt=0, description="icp, plicp: correspondence search radius in the first iterations, m"
    )
    final_radius: float = Field(0.10, gt=0, description="icp, plicp: correspondence search radius once close, m")
    max_distance: float = Field(0.20, gt=0, description="icp, plicp: residuals above this are outliers, m")
    trim_fraction: float = Field(
        0.1, ge=0, lt=0.9, description="icp, plicp: the worst fraction of the inliers dropped each iteration"
    )
    epsilon_xy: float = Field(1e-4, gt=0, description="icp, plicp: converged when a step moves the pose less, m")
    epsilon_theta: float = Field(1e-4, gt=0, description="icp, plicp: converged when a step turns the pose less, rad")
    min_correspondences: int = Field(20, ge=3, description="icp, plicp: with fewer pairs the match fails")
    coarse_refinements: int = Field(0, ge=0, le=10, description="plicp: hill-climbing halvings before PL-ICP (0: none)")
    coarse_max_shift: float = Field(
        0.2, gt=0, description="plicp: the coarse search moves the pose at most this far, m"
    )
    # plicp: a point must project onto the segment between its two map points (the span of the means a
    # fitted line runs through) or at most this many cells beyond its ends (past the end of a mapped
    # surface the line is a guess); in every iteration
    line_extension: float = Field(
        1000.0, ge=0.0,
        description="plicp: a point must project onto its map line at most this many cells past its ends",
    )
    # plicp: the line of a correspondence: 2 is Censi's, through the two nearest cell means; more fits the
    # line to that many nearest means (a surface two cells thick, like a wire-mesh face, then gives a
    # line along it, where the two nearest may lie across it and pull the scan along the aisle)
    line_points: int = Field(
        2, ge=2, le=8,
        description="plicp: a correspondence's line is fitted to this many nearest cell means (2: Censi's)",
    )
    # plicp, with line_points > 2: once the match is close (the search radius down to final_radius), the
    # line is instead fitted to every occupied cell mean within this many cells of the nearest one, each
    # weighted by its hits, where those lie along a line (elsewhere, before, and with 0, the line_points
    # nearest, unweighted)
    line_window: int = Field(
        0, ge=0, le=4,
        description="plicp, line_points > 2: once close, the line through the weighted means this many cells around",
    )
    # pull towards the noise-free odometry prediction, in units of one correspondence's information; holds
    # the directions a scan does not constrain (a featureless aisle) at the odometry
    prior_weight_xy: float = Field(
        0.0, ge=0,
        description="pull towards the odometry prediction in x, y, in units of one correspondence's information",
    )
    prior_weight_theta: float = Field(
        0.0, ge=0, description="pull towards the odometry prediction in heading (information, 1/rad^2)"
    )


class ResamplerConfig(_Section):
    kind: Literal["systematic", "classified"] = Field(
        "classified", description="resampling: classified (ours) or systematic (GMapping's)"
    )
    neff_threshold: float = Field(
        0.5, gt=0, le=1.0, description="resample when Neff < neff_threshold * N (GMapping resampleThreshold)"
    )
    neff_gate: bool = Field(True, description="classified: resample only when the Neff test fires")
    high: float = Field(2.0, gt=0, description="classified: a particle with weight >= high / N is a high-weight one")
    low: float = Field(0.5, ge=0, description="classified: a particle with weight < low / N is dropped")

    @model_validator(mode="after")
    def _check(self) -> "ResamplerConfig":
        if not self.low < self.high:
            raise ValueError("need low < high")
        return self


class FilterConfig(_Section):
    particles: int = Field(30, ge=1, le=10000, description="number of particles (GMapping particles)")
    linear_update: float = Field(
        1.0, ge=0, description="process a scan after this much travel, m (GMapping linearUpdate)"
    )
    angular_update: float = Field(0.5, ge=0, description="... or this much turning, rad (GMapping angularUpdate)")
    temporal_update: float = Field(-1.0, description="... or this much time, s; <= 0: off (GMapping temporalUpdate)")
    obs_gain: float = Field(3.0, gt=0, description="GMapping ogain: particle weights exp((l - l_max) / (obs_gain * N))")
    seed: int = Field(
        0, ge=0,
        description="seed of the one generator every random draw comes from (0 or more: numpy takes no negative seed)",
    )
    # poses of the scans between processed ones: "odometry" carries the last processed pose forward by
    # odometry (GMapping); "matched" also scan-matches each of them against the best particle's map
    fill: Literal["odometry", "matched"] = Field(
        "odometry",
        description="poses of the scans between processed ones: odometry (GMapping) or matched in the best map",
    )
    # then spread the gap between the carried-forward pose and the next processed pose over the scans
    # between, in proportion to the distance travelled (a smoother for the trajectory; the map is the same)
    fill_smoothing: bool = Field(False, description="spread the gap to the next processed pose over the scans between")
    # where a scan hardly holds the robot along its way (a corridor's far end out of the laser's reach, an
    # aisle between mesh) the map follows the odometry's scale error; learnt where the scans do hold it
    # (coopslam.filter.odomscale)
    odometry_scale: bool = Field(
        False, description="learn the wheel odometry's scale from the matched steps and correct its translation by it"
    )
    # a tracked scan's match is rejected (the prediction kept) if it moves the pose farther than this
    track_gate_xy: float = Field(
        0.15, gt=0, description="a tracked scan's match that moves the pose farther is rejected, m"
    )
    track_gate_theta: float = Field(0.1, gt=0, description="... or that turns it more, rad")
    laser_search_radius: float = Field(
        0.6, gt=0, description="laser odometry: a match farther than this from its guess is rejected, m"
    )
    # laser odometry's correlative window search before PL-ICP, half widths around its guess (both 0: none)
    laser_window_xy: float = Field(
        0.2, ge=0, le=2.0,
        description="laser odometry: half width in x, y of the correlative search before PL-ICP, m (both 0: none)",
    )
    laser_window_theta: float = Field(0.4, ge=0, le=3.14, description="laser odometry: its half width in heading, rad")


class BackendConfig(_Section):
    """The back end (:mod:`coopslam.posegraph`): a pose graph over the processed scans that closes the
    loops the filter missed, and every scan located again in the final map.

    Nodes are the processed scans, tied in sequence by the filter's steps between them; groups of
    ``submap_nodes`` consecutive scans are drawn into submaps; each new node is searched in the earlier
    submaps near it (branch and bound over a wide window, PL-ICP, confirmation by a second match:
    :mod:`coopslam.posegraph.loops`); the graph is solved every ``optimize_every`` nodes once new
    loops are in, and at the end, robustly (:mod:`coopslam.posegraph.graph`). Measured in
    docs/RESULTS.md, "Loop closure"."""

    enabled: bool = Field(
        False, description="the loop-closing back end (on in the improved preset; coopslam map --loops / --no-loops)"
    )
    submap_nodes: int = Field(10, ge=2, description="consecutive processed scans per submap")
    # the filter's step between two processed scans, its standard deviations: along, across, heading (rad),
    # from simulated hen-house truth (bench/graph_edges.py): the heading's is that of the steps chained
    # over 10-100 steps (errors of single steps partly cancel), with a margin; looser, the chain bends
    # to fit two loops that match the next aisle
    step_sigma: tuple[float, float, float] = Field(
        (0.01, 0.005, 0.002),
        description="the filter's step between processed scans, its sigmas: along, across (m), heading (rad)",
    )
    loop_radius: float = Field(
        15.0, gt=0, description="submaps searched lie with their centre within this of the node's estimate, m"
    )
    loop_min_gap_nodes: int = Field(20, ge=1, description="... and their scans at least this many nodes back")
    loop_candidates: int = Field(3, ge=1, description="submaps searched per node at most, nearest first")
    loop_min_coverage: float = Field(
        0.3, ge=0, le=1, description="... that have observed where at least this share of the node's endpoints lie"
    )
    # the search window's half width: (at least, per metre of the filter's travel between the two, at most)
    loop_window_xy: tuple[float, float, float] = Field(
        (1.0, 0.05, 5.0),
        description="the search window's half width in x, y: at least, per metre travelled between, at most (m)",
    )
    loop_window_theta: tuple[float, float, float] = Field(
        (0.1745, 0.005236, 0.5236),
        description="its half width in heading: at least, per metre travelled between, at most (rad)",
    )
    loop_min_score: float = Field(
        0.6, gt=0, le=1, description="the search's best pose must score this (mean likelihood, 0 to 1)"
    )
    # ... and be unique: the best pose this far (m) or farther from it scores under ratio times as much
    loop_unique_radius: float = Field(
        0.5, gt=0, description="a match must be unique: the best pose this far or farther from it, m, ..."
    )
    loop_unique_ratio: float = Field(0.9, gt=0, le=1, description="... scores under this share of its score")
    loop_confirm_nodes: int = Field(
        40, ge=1, description="a match is confirmed by another agreeing one of a scan at most this many nodes away"
    )
    loop_degenerate_ratio: float = Field(
        0.25, ge=0, lt=1, description="directions of a match weaker than this share of its strongest are left free"
    )
    loop_sigma: float = Field(0.02, gt=0, description="the most a loop match claims in its strongest direction, m")
    match_sigma: float = Field(
        0.05, gt=0, description="a PL-ICP pair's residual, m: scales a match's J^T J to information"
    )
    search_resolution: float = Field(0.1, gt=0, description="cell of the search's likelihood grid, m")
    search_sigma: float = Field(0.15, gt=0, description="blur of that grid, m")
    # far enough to reach both side walls from a hen house's cross aisle, where the row ends repeat
    # every aisle: within 10 m, the next aisle's end looked the same
    search_range: float = Field(20.0, gt=0, description="endpoints within this range are searched with, m")
    search_step_range: float = Field(
        10.0, gt=0, description="the search's heading step moves an endpoint this far out by one of its cells, m"
    )
    search_radius: float = Field(
        25.0, gt=0, description="a submap's search grid holds its cells within this of its centre, m"
    )
    search_depth: int = Field(5, ge=0, le=10, description="levels of the branch and bound's pyramid")
    optimize_every: int = Field(10, ge=1, description="nodes between solutions of the graph while mapping")
    # each solution costs more as the graph grows: this keeps the solutions' total cost in proportion to
    # the run's length
    optimize_growth: float = Field(
        0.1, ge=0, description="... and at least this share of the nodes of the last solution"
    )
    robust_chi2: float = Field(9.0, gt=0, description="a loop edge above this chi-square at the solution is an outlier")
    iterations: int = Field(15, ge=1, description="Gauss-Newton steps per graduation step")
    # every scan located again (PL-ICP, the filter's matcher) in the map drawn from the processed scans'
    # final poses
    relocate: bool = Field(True, description="every scan located again in the final map (PL-ICP)")
    # wider than the filter's track gates: a scan that tracking against the growing map left off, the
    # whole map corrects (on the Freiburg logs by up to 0.4 m and 0.4 rad)
    relocate_gate_xy: float = Field(
        1.0, gt=0, description="a scan's match in the final map that moves it farther is not taken, m"
    )
    relocate_gate_theta: float = Field(0.5, gt=0, description="... or that turns it more, rad")
    # where a solution while mapping moves the filter's current pose farther than this, and explains the
    # current scan far better than the filter's own trajectory (posegraph/reanchor.py), the filter goes on
    # from it: one map drawn at the solved poses, every particle moved with the best. Then the filter
    # meets a loop's first pass where the loops put it, instead of jumping onto it
    reanchor_xy: float | None = Field(
        None, gt=0, description="the filter goes on from a solution that moves its pose farther, m (none: never)"
    )
    reanchor_theta: float = Field(0.02, gt=0, description="... or turns it more, rad")
    reanchor_evidence: float = Field(
        2.0, ge=1, description="... and whose map of the older nodes scores the scan this many times the filter's"
    )
    # a scan starts relocation where the run put it, most within a centimetre of its match: it needs a
    # narrower coarse start than the filter's sampled particles
    relocate_coarse_refinements: int | None = Field(
        None, ge=0, le=10,
        description="relocation: hill-climbing halvings before PL-ICP (none: the matcher's coarse_refinements)",
    )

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
    max_range: float | None = Field(None, gt=0, description="readings at or beyond are no-hits, m (null: from the log)")
    usable_range: float | None = Field(
        None, gt=0, description="beams beyond are clipped: they only clear free space, m"
    )
    # beams with no return (at the maximum range, or +inf) clear free space this far (None: ignored, as
    # GMapping does); for a sensor that reports "nothing in range" reliably, e.g. a Mid-360 down an aisle
    no_return_free: float | None = Field(
        None, gt=0, description="beams with no return clear free space this far, m (null: ignored, as GMapping does)"
    )
    flaser_fov_steps: Literal["n-1", "n", "gmapping"] = Field(
        "n-1", description="how a CARMEN FLASER line's 180 degrees spread over its n beams: n-1 or n steps, or as GMapping reads them"
    )
    odometry: Literal["wheel", "laser", "auto"] = Field(
        "auto", description="motion input: wheel, laser (scan-to-map PL-ICP) or auto (wheel when the input has it)"
    )
    # a jump beyond is a corrupted pose, refused with its file and line (one +1 km pose otherwise builds a
    # map of hundreds of MB around it). A robot moves centimetres between scans; 10 m leaves room for gaps
    max_odometry_jump: float | None = Field(
        10.0, gt=0, description="the most the wheel odometry may move between two consecutive scans, m (null: any)"
    )


class Config(_Section):
    preset: str = Field(
        "improved", description="the preset this configuration started from (a label: the values below are what runs)"
    )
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
    # guess, and matching to it bends the hen house's aisles (docs/RESULTS.md, "A line only where the map
    # has its surface": what it gains and what it costs).
    "improved": {
        "preset": "improved",
        "matcher": {"kind": "plicp", "coarse_refinements": 3, "prior_weight_xy": 3.0, "prior_weight_theta": 1.0,
                    "voxel": 0.05, "line_points": 5, "line_window": 2, "line_extension": 1.0},
        "resampler": {"kind": "classified"},
        # the wheel odometry's scale learnt from the matches (docs/RESULTS.md, "The wheel odometry's scale, learnt")
        "filter": {"fill": "matched", "fill_smoothing": True, "odometry_scale": True},
        # and the loop-closing back end (off: --no-loops, the filter alone; docs/RESULTS.md,
        # "Loop closure")
        "backend": {"enabled": True, "relocate_coarse_refinements": 1, "reanchor_xy": 0.1},
    },
}


def _validate(data: dict, where: str) -> Config:
    """``data`` as a Config, strictly: validated as JSON is, where a number field takes a number (an
    integer field an integer) and a boolean field ``true`` or ``false``, never a string or a boolean
    for a number (pydantic's default would read ``particles: true`` as 1); lists are read as tuples."""
    try:
        return Config.model_validate_json(strict_json(data), strict=True)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        got = f" (got {first['input']!r})" if not isinstance(first.get("input"), dict) else ""
        raise ConfigError(f"{where}: {loc}: {first['msg']}{got}") from err


def strict_json(data) -> str:
    """``data`` (read from YAML, or built in code) as JSON for a strict pydantic validation.
    ConfigError for data JSON cannot hold (a YAML alias that contains itself)."""
    try:
        return json.dumps(data, default=_plain)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"not plain values: {err}") from err


def _plain(value):
    """A value JSON cannot hold as it is: a NumPy scalar as its Python number, anything else (a YAML
    date) as text, which no number or boolean field takes."""
    item = getattr(value, "item", None)
    return item() if callable(item) else str(value)


def preset(name: str) -> Config:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (choose from {', '.join(PRESETS)})")
    return Config().updated(PRESETS[name])


def load_config(path: str | Path) -> Config:
    """Read a YAML written by :meth:`Config.to_yaml` (or any subset of it, on top of its preset).
    ConfigError, in one line naming the file, for anything wrong with it (see :mod:`coopslam.yamlfile`)."""
    path = Path(path)
    try:
        data = read_yaml(path)
    except InputError as err:
        raise ConfigError(str(err)) from err
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections")
    name = data.get("preset", "improved")
    if not isinstance(name, str):
        raise ConfigError(f"{path}: preset: expected a name, got {name!r}")
    base = preset(name)
    try:
        return base.updated(data)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}".replace("configuration: ", "")) from err
