"""Configuration: unknown keys rejected, the two presets, YAML round trip, invalid values as ConfigError."""

from __future__ import annotations

import re

import numpy as np
import pydantic
import pytest
import yaml

from coopslam.config import (
    MIN_RESOLUTION,
    PRESETS,
    Config,
    InputConfig,
    MapConfig,
    MatcherConfig,
    ResamplerConfig,
    load_config,
    preset,
)
from coopslam.errors import ConfigError


def test_presets():
    g = preset("gmapping")
    assert (g.preset, g.matcher.kind, g.resampler.kind) == ("gmapping", "hillclimb", "systematic")
    i = preset("improved")
    assert (i.preset, i.matcher.kind, i.resampler.kind) == ("improved", "plicp", "classified")
    assert set(PRESETS) == {"gmapping", "improved"}
    assert g.motion == i.motion and g.filter.particles == i.filter.particles
    # the same map geometry and log-odds; GMapping's particle maps hold hits only, its written map counts
    assert g.map == i.map.model_copy(update={"filter_free_space": False, "export_model": "counts"})
    assert (g.matcher.free_cell, g.input.flaser_fov_steps) == ("none", "gmapping")
    assert (i.matcher.free_cell, i.input.flaser_fov_steps) == ("beam", "n-1")
    with pytest.raises(ConfigError, match="unknown preset"):
        preset("cartographer")


@pytest.mark.parametrize("changes,where", [
    ({"matcher": {"kernal_size": 2}}, "matcher.kernal_size"),
    ({"filters": {"particles": 2}}, "filters"),
    ({"map": {"resolution": 0.05, "origin": [0, 0]}}, "map.origin"),
])
def test_unknown_keys_rejected(changes, where):
    with pytest.raises(ConfigError, match=where.replace(".", r"\.")):
        Config().updated(changes)
    with pytest.raises(pydantic.ValidationError):
        MatcherConfig(kernal_size=2)


@pytest.mark.parametrize("changes", [
    {"map": {"resolution": -0.05}},
    {"map": {"resolution": 0.0}},
    {"map": {"tile_size": 12}},
    {"map": {"l_free": 0.4}},
    {"map": {"occupied_logodds": 5.0}},
    {"matcher": {"kind": "ndt"}},
    {"matcher": {"trim_fraction": 0.95}},
    {"matcher": {"min_correspondences": 2}},
    {"resampler": {"low": 2.0, "high": 1.5}},
    {"resampler": {"neff_threshold": 0.0}},
    {"filter": {"particles": 0}},
    {"filter": {"particles": "many"}},
    {"filter": {"laser_window_xy": -0.1}},
    {"filter": {"laser_window_theta": 4.0}},
    {"motion": {"trans_from_trans": -0.1}},
    {"input": {"odometry": "gps"}},
])
def test_invalid_values_give_config_error(changes):
    with pytest.raises(ConfigError):
        Config().updated(changes)


def test_sections_are_frozen_and_updated_copies():
    cfg = preset("improved")
    with pytest.raises(pydantic.ValidationError):
        cfg.filter.particles = 3  # type: ignore[misc]
    new = cfg.updated({"filter": {"particles": 5}, "matcher": {"max_iterations": 7}})
    assert (new.filter.particles, new.matcher.max_iterations) == (5, 7)
    assert new.filter.obs_gain == cfg.filter.obs_gain and new.matcher.kind == "plicp"  # the rest kept
    assert cfg.filter.particles == 30  # the original is unchanged


def test_load_config_round_trip(tmp_path):
    cfg = preset("gmapping").updated({
        "filter": {"particles": 7, "seed": 42},
        "map": {"resolution": 0.025, "tile_size": 32},
        "matcher": {"score_sigma": 0.07},
        "resampler": {"neff_threshold": 0.4},
        "input": {"usable_range": 12.5},
    })
    path = tmp_path / "config.yaml"
    path.write_text(cfg.to_yaml())
    back = load_config(path)
    assert back == cfg
    assert back.to_yaml() == cfg.to_yaml()
    assert list(yaml.safe_load(cfg.to_yaml())) == ["preset", "input", "filter", "motion", "map", "matcher", "resampler", "backend"]


def test_load_config_subset_on_its_preset(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("preset: gmapping\nfilter:\n  particles: 5\n")
    cfg = load_config(path)
    assert cfg.matcher.kind == "hillclimb" and cfg.resampler.kind == "systematic" and cfg.filter.particles == 5
    path.write_text("matcher:\n  kind: icp\n")  # no preset: the improved one
    cfg = load_config(path)
    assert cfg.preset == "improved" and cfg.matcher.kind == "icp" and cfg.resampler.kind == "classified"
    path.write_text("")
    assert load_config(path) == preset("improved")


@pytest.mark.parametrize("text,match", [
    ("map:\n  resolution: -1\n", r"map\.resolution"),
    ("matcher:\n  bogus: 1\n", r"matcher\.bogus"),
    ("- a\n- b\n", "mapping"),
    ("map: [unclosed\n", r"bad\.yaml:2:1: invalid YAML: expected .*"),
    ("preset: nonesuch\n", "unknown preset"),
])
def test_load_config_errors_name_the_file(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load_config(path)
    assert "bad.yaml" in str(err.value) or "unknown preset" in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "nope.yaml")


def test_section_validators_directly():
    with pytest.raises(pydantic.ValidationError, match="power of two"):
        MapConfig(tile_size=24)
    with pytest.raises(pydantic.ValidationError, match="low < high"):
        ResamplerConfig(low=1.0, high=1.0)
    assert MapConfig(tile_size=64).tile_size == 64


# -- files a person wrote: one line for anything wrong, strict types ------------------------------


def test_binary_and_undecodable_files_are_one_line(tmp_path):
    png = tmp_path / "map.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR")
    with pytest.raises(ConfigError, match=r"map\.png:3: not a text file \(NUL byte\)"):
        load_config(png)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"filter:\n  particles: 5 # \xe9t\xe9\n")
    with pytest.raises(ConfigError, match=r"latin\.yaml:2: not a text file"):
        load_config(latin)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path)  # a folder


def test_invalid_yaml_is_one_line_with_line_and_column(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("filter:\n  particles: 5\n  seed: [1, 2\nmap: {}\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}:4:") and "invalid YAML" in msg, msg


def test_a_byte_order_mark_is_skipped(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbffilter:\n  particles: 7\n")
    assert load_config(path).filter.particles == 7


@pytest.mark.parametrize("text, where", [
    ("filter:\n  particles: true\n", "filter.particles"),  # was read as 1 particle
    ("filter:\n  particles: '30'\n", "filter.particles"),
    ("filter:\n  particles: 30.0\n", "filter.particles"),
    ("map:\n  resolution: yes\n", "map.resolution"),
    ("map:\n  resolution: '0.05'\n", "map.resolution"),
    ("backend:\n  enabled: 1\n", "backend.enabled"),
    ("resampler:\n  neff_gate: 'no'\n", "resampler.neff_gate"),
    ("map:\n  l_occ: .nan\n", "map.l_occ"),
    ("matcher:\n  line_extension: .inf\n", "matcher.line_extension"),
    ("filter:\n  seed: 2024-01-01\n", "filter.seed"),
])
def test_values_of_the_wrong_type_are_refused_not_coerced(tmp_path, text, where):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(where)):
        load_config(path)


def test_numbers_of_the_right_kind_still_pass(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("map:\n  resolution: 1\nfilter:\n  particles: 12\nbackend:\n  step_sigma: [0.02, 0.01, 0.01]\n")
    cfg = load_config(path)
    assert cfg.map.resolution == 1.0 and cfg.filter.particles == 12 and cfg.backend.step_sigma == (0.02, 0.01, 0.01)
    assert Config().updated({"filter": {"particles": np.int64(4), "seed": np.int64(3)}}).filter.particles == 4


def test_negative_seeds_and_too_fine_cells_are_refused(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("filter:\n  seed: -5\n")
    with pytest.raises(ConfigError, match="filter.seed"):
        load_config(path)
    for key in ("resolution", "export_resolution"):
        with pytest.raises(ConfigError, match=f"map.{key}"):
            Config().updated({"map": {key: 1e-4}})
    assert Config().updated({"map": {"resolution": MIN_RESOLUTION}}).map.resolution == MIN_RESOLUTION


def test_the_odometry_jump_bound_is_an_input_setting():
    assert InputConfig().max_odometry_jump == 10.0
    assert Config().updated({"input": {"max_odometry_jump": None}}).input.max_odometry_jump is None
    with pytest.raises(ConfigError, match="input.max_odometry_jump"):
        Config().updated({"input": {"max_odometry_jump": 0}})
