"""Shared fixtures: a seeded generator and a small map of the synthetic room (tests/synthetic.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.synthetic import build_maps, scan_at

# Robot poses the room map is built from: spread over the room, all four quadrants.
MAP_POSES = np.array([[-0.4, -0.6, 0.2], [1.8, 0.2, 2.0], [-2.0, 1.5, -0.9], [0.2, 1.2, -2.6], [-2.2, -1.4, 0.7]])


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def room_map():
    """One map of the room from 360-beam noise-free scans at MAP_POSES (beams clipped at 4 m)."""
    scans = [scan_at(p, n_beams=360, usable_range=4.0) for p in MAP_POSES]
    return build_maps(MAP_POSES, scans)
