"""The plain data types: shapes and dtypes checked once, at construction."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.types import Trajectory


def test_trajectory_validates_shapes():
    t = Trajectory([1, 2], [[0, 0, 0], [1, 1, 1]])
    assert len(t) == 2 and t.stamps.dtype == np.float64 and t.poses.dtype == np.float64
    with pytest.raises(ValueError):
        Trajectory([1, 2], [[0, 0, 0]])
    with pytest.raises(ValueError):
        Trajectory([1], [[0, 0]])
