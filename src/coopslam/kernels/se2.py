"""SE(2) helpers for the kernels: numba twins of :mod:`coopslam.se2`."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["wrap_angle"]


@njit(cache=True, nogil=True)
def wrap_angle(a):
    """Angle a (rad) wrapped to [-pi, pi), as :func:`coopslam.se2.wrap_angle`."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi
