"""BaseBounds: keep base height and pitch within bounds, as acceleration inequalities."""

from __future__ import annotations

import numpy as np

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel


class BaseBounds:
    """Bound the base height ``z`` in [m] and pitch in [rad] over a look-ahead horizon.

    With ``y`` the value, ``y_dot`` its rate and ``y_ddot = J_y a + drift_y`` its
    acceleration, the rows keep ``y + y_dot h + y_ddot h^2 / 2`` within ``[lo, hi]``.
    Pitch is measured in the heading frame (the base frame turned back by its yaw).
    Where the state is already outside a bound, the row only asks to move back.

    Args:
        robot: floating-base robot model.
        frame: base frame name.
        height: ``(z_min, z_max)`` of the base frame origin in [m] (world z).
        pitch: ``(pitch_min, pitch_max)`` in [rad].
        horizon: look-ahead ``h`` in [s].
    """

    def __init__(self, robot: RobotModel, frame: str, height: tuple[float, float] = (0.25, 0.65),
                 pitch: tuple[float, float] = (-0.5, 0.5), horizon: float = 0.1) -> None:
        if not robot.floating_base:
            raise ConfigurationError("BaseBounds needs a floating-base robot")
        for name, (lo, hi) in (("height", height), ("pitch", pitch)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ConfigurationError(f"{name} must be a finite (low, high) with low < high; "
                                         f"got {(lo, hi)}")
        if not (np.isfinite(horizon) and horizon > 0):
            raise ConfigurationError(f"horizon must be finite and > 0; got {horizon}")
        self.frame_id = robot.frame_id(frame)
        self.height = (float(height[0]), float(height[1]))
        self.pitch = (float(pitch[0]), float(pitch[1]))
        self.horizon = float(horizon)

    def rows(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(C_a, lo, hi)`` with ``lo <= C_a a <= hi`` (2 rows: height, pitch)."""
        placement = robot.frame_placement(self.frame_id)
        rot = placement.rotation
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        J = robot.frame_jacobian(self.frame_id)
        drift = robot.frame_drift(self.frame_id)
        # heading-frame y axis (pitch axis) in world axes
        axis = np.array([-s, c, 0.0])
        C = np.vstack([J[2], axis @ J[3:]])
        d = np.array([drift[2], axis @ drift[3:]])
        vel = C @ robot.v
        r_h = rot.copy()
        r_h[:2] = np.array([[c, s], [-s, c]]) @ rot[:2]  # heading frame from base
        pitch = np.arctan2(-r_h[2, 0], np.hypot(r_h[0, 0], r_h[1, 0]))
        value = np.array([placement.translation[2], pitch])
        lo_b = np.array([self.height[0], self.pitch[0]])
        hi_b = np.array([self.height[1], self.pitch[1]])
        h = self.horizon
        lo = 2.0 * (lo_b - value - vel * h) / h**2 - d
        hi = 2.0 * (hi_b - value - vel * h) / h**2 - d
        crossed = lo > hi
        lo[crossed] = np.minimum(lo[crossed], hi[crossed])
        hi[crossed] = np.maximum(lo[crossed], hi[crossed])
        return C, lo, hi
