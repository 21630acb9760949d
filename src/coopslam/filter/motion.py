"""GMapping's odometry motion model (``MotionModel::drawFromMotion``), vectorized over particles."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import MotionConfig
from ..se2 import compose, relative

__all__ = ["OdometryMotionModel"]


@dataclass(frozen=True)
class OdometryMotionModel:
    """Sample particle poses after the odometry moved from ``odom_from`` to ``odom_to``.

    The odometry increment (dx, dy, dtheta), in the frame of ``odom_from``, is perturbed by zero-mean
    Gaussian noise whose standard deviations are
      x: trans_from_trans*|dx| + trans_from_rot*|dtheta| + lateral_factor*trans_from_trans*|dy|
      y: trans_from_trans*|dy| + trans_from_rot*|dtheta| + lateral_factor*trans_from_trans*|dx|
      theta: rot_from_rot*|dtheta| + rot_from_trans*hypot(dx, dy)
    and composed onto each particle's pose.
    """

    config: MotionConfig

    def sample(self, poses: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray, rng: np.random.Generator,
               scale: float = 1.0) -> np.ndarray:
        """poses: float64 (N, 3). Returns the sampled poses, float64 (N, 3); noise times ``scale``."""
        return self.sample_increment(poses, relative(odom_from, odom_to), rng, scale)

    def sample_increment(self, poses: np.ndarray, delta: np.ndarray, rng: np.random.Generator,
                         scale: float = 1.0) -> np.ndarray:
        """Compose a motion increment (dx, dy, dtheta) in the robot frame onto each pose, with the noise
        above times ``scale``."""
        c = self.config
        dx, dy, dth = (float(v) for v in delta)
        n = poses.shape[0]
        sxy = c.lateral_factor * c.trans_from_trans
        sx = c.trans_from_trans * abs(dx) + c.trans_from_rot * abs(dth) + sxy * abs(dy)
        sy = c.trans_from_trans * abs(dy) + c.trans_from_rot * abs(dth) + sxy * abs(dx)
        st = c.rot_from_rot * abs(dth) + c.rot_from_trans * np.hypot(dx, dy)
        noise = rng.standard_normal((n, 3)) * (scale * np.array([sx, sy, st]))
        return compose(poses, np.array([dx, dy, dth]) + noise)
