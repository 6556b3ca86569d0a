"""BaseBounds: keep base height and pitch within bounds, as acceleration inequalities."""

from __future__ import annotations

import numpy as np

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel


class BaseBounds:
    """Bound heights in [m] and the base pitch in [rad] over a look-ahead horizon.

    With ``y`` the value, ``y_dot`` its rate and ``y_ddot = J_y a + drift_y`` its
    acceleration, the rows keep ``y + y_dot h + y_ddot h^2 / 2`` within ``[lo, hi]``.
    Pitch is measured in the heading frame (the base frame turned back by its yaw).
    Where the state is already outside a bound, the row only asks to move back.

    Args:
        robot: floating-base robot model.
        frame: base frame name.
        height: ``(z_min, z_max)`` in [m] (world z) of the base frame origin and of every
            frame in ``height_frames``.
        pitch: ``(pitch_min, pitch_max)`` in [rad].
        horizon: look-ahead ``h`` in [s].
        height_frames: more frames whose height is bounded, frame name -> ``(z_min,
            z_max)`` (e.g. the knees: a squat with a pitched base can put them on the
            ground while the base origin is still high).
    """

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        height: tuple[float, float] = (0.25, 0.65),
        pitch: tuple[float, float] = (-0.5, 0.5),
        horizon: float = 0.1,
        height_frames: dict[str, tuple[float, float]] | None = None,
    ) -> None:
        if not robot.floating_base:
            raise ConfigurationError("BaseBounds needs a floating-base robot")
        for name, (lo, hi) in (("height", height), ("pitch", pitch)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ConfigurationError(
                    f"{name} must be a finite (low, high) with low < high; got {(lo, hi)}"
                )
        if not (np.isfinite(horizon) and horizon > 0):
            raise ConfigurationError(f"horizon must be finite and > 0; got {horizon}")
        self.frame_id = robot.frame_id(frame)
        self.height_ids = [
            (robot.frame_id(f), float(lo), float(hi))
            for f, (lo, hi) in (height_frames or {}).items()
        ]
        self.height = (float(height[0]), float(height[1]))
        self.pitch = (float(pitch[0]), float(pitch[1]))
        self.horizon = float(horizon)

    def rows(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(C_a, lo, hi)``: rows base height, pitch, then each height frame."""
        placement = robot.frame_placement(self.frame_id)
        rot = placement.rotation
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        J = robot.frame_jacobian(self.frame_id)
        drift = robot.frame_drift(self.frame_id)
        # heading-frame y axis (pitch axis) in world axes
        axis = np.array([-s, c, 0.0])
        rows = [J[2], axis @ J[3:]]
        d = [drift[2], axis @ drift[3:]]
        r_h = rot.copy()
        r_h[:2] = np.array([[c, s], [-s, c]]) @ rot[:2]  # heading frame from base
        pitch = np.arctan2(-r_h[2, 0], np.hypot(r_h[0, 0], r_h[1, 0]))
        value = [placement.translation[2], pitch]
        lo_b = [self.height[0], self.pitch[0]]
        hi_b = [self.height[1], self.pitch[1]]
        for fid, f_lo, f_hi in self.height_ids:
            rows.append(robot.frame_jacobian(fid)[2])
            d.append(robot.frame_drift(fid)[2])
            value.append(robot.frame_placement(fid).translation[2])
            lo_b.append(f_lo)
            hi_b.append(f_hi)
        C = np.vstack(rows)
        d, value = np.array(d), np.array(value)
        lo_b, hi_b = np.array(lo_b), np.array(hi_b)
        vel = C @ robot.v
        h = self.horizon
        lo = 2.0 * (lo_b - value - vel * h) / h**2 - d
        hi = 2.0 * (hi_b - value - vel * h) / h**2 - d
        crossed = lo > hi
        lo[crossed] = np.minimum(lo[crossed], hi[crossed])
        hi[crossed] = np.maximum(lo[crossed], hi[crossed])
        return C, lo, hi
