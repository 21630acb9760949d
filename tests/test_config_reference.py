"""docs/CONFIG.md is the reference generated from the models, and docs/GMAPPING.md names real keys."""

from __future__ import annotations

import re
from pathlib import Path

from coopslam.config import Config
from coopslam.config_reference import COMMAND, reference_markdown

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _keys() -> set[str]:
    return {f"{section}.{key}" for section, f in Config.model_fields.items() if hasattr(f.annotation, "model_fields")
            for key in f.annotation.model_fields}


def test_config_reference_is_up_to_date():
    assert (DOCS / "CONFIG.md").read_text(encoding="utf-8") == reference_markdown(), (
        f"docs/CONFIG.md is stale: run `{COMMAND}`")


def test_every_field_is_described_and_listed():
    text = reference_markdown()
    for section, f in Config.model_fields.items():
        model = f.annotation
        if not hasattr(model, "model_fields"):
            continue
        for key, field in model.model_fields.items():
            assert field.description, f"{section}.{key} has no Field(description=...)"
            assert f"| `{section}.{key}` |" in text


def test_gmapping_table_names_only_real_keys():
    text = (DOCS / "GMAPPING.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`((?:input|filter|motion|map|matcher|resampler|backend)\.[a-z_]+)`", text))
    assert named and named <= _keys(), sorted(named - _keys())
    for gmapping in ("srr", "srt", "str", "stt", "linearUpdate", "angularUpdate", "temporalUpdate", "particles",
                     "sigma", "kernelSize", "lstep", "astep", "iterations", "lsigma", "ogain", "lskip",
                     "minimumScore", "resampleThreshold", "delta", "maxRange", "maxUrange", "llsamplerange"):
        assert f"`{gmapping}`" in text, gmapping
