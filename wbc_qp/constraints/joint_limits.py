"""Joint position and velocity limits as bounds on the joint accelerations."""

from __future__ import annotations

import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel


class JointLimits:
    """Acceleration bounds that keep joints inside their position and velocity limits.

    Position: ``q + v h + a h^2 / 2`` stays within ``[q_min, q_max]`` over the horizon
    ``h``; velocity: ``v + a dt`` stays within ``+-v_max``. Where the current state is
    already outside (so the bounds cross), the bound is relaxed to the midpoint rather
    than made infeasible.

    Args:
        robot: the robot model (limits from its URDF).
        horizon: position-limit look-ahead ``h`` in [s] (> 0).
        dt: control period for the velocity limit in [s] (> 0).
        margin: position margin in [rad] / [m] kept from the limits (>= 0).
    """

    def __init__(
        self, robot: RobotModel, horizon: float = 0.05, dt: float = 0.004, margin: float = 0.0
    ) -> None:
        for name, val in (("horizon", horizon), ("dt", dt)):
            if not (np.isfinite(val) and val > 0):
                raise ConfigurationError(f"{name} must be finite and > 0; got {val}")
        if not (np.isfinite(margin) and margin >= 0):
            raise ConfigurationError(f"margin must be finite and >= 0; got {margin}")
        self.horizon, self.dt, self.margin = float(horizon), float(dt), float(margin)
        self._lo = robot.q_lower + margin
        self._hi = robot.q_upper - margin
        self._vmax = robot.v_max.copy()
        self._vmax[: robot.n_base] = np.inf
        finite = np.isfinite(self._lo[robot._scalar_v]) & np.isfinite(self._hi[robot._scalar_v])
        self._limited_v = robot._scalar_v[finite]
        self._limited_q = robot._scalar_q[finite]

    def fill_bounds(self, robot: RobotModel, lb: np.ndarray, ub: np.ndarray) -> None:
        """Write :meth:`bounds` into ``lb[:nv]`` and ``ub[:nv]``."""
        if _compiled.ENABLED:
            _kernels.joint_limit_bounds(
                robot.v,
                robot.q,
                self._vmax,
                self._lo,
                self._hi,
                self._limited_v,
                self._limited_q,
                self.horizon,
                self.dt,
                lb,
                ub,
            )
            return
        lb[: robot.nv], ub[: robot.nv] = self.bounds(robot)

    def bounds(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(a_min, a_max)`` over the nv velocity coordinates."""
        v = robot.v
        h = self.horizon
        lo = (-self._vmax - v) / self.dt
        hi = (self._vmax - v) / self.dt
        # position bounds exist only where both limits are finite (1-dof joints);
        # elsewhere they are -inf / +inf and leave the velocity bounds as they are
        iv = self._limited_v
        if iv.size:
            q, vv = robot.q[self._limited_q], v[iv]
            lo[iv] = np.maximum(2.0 * (self._lo[iv] - q - vv * h) / h**2, lo[iv])
            hi[iv] = np.minimum(2.0 * (self._hi[iv] - q - vv * h) / h**2, hi[iv])
        crossed = lo > hi
        if crossed.any():
            mid = 0.5 * (lo[crossed] + hi[crossed])
            lo[crossed] = mid
            hi[crossed] = mid
        return lo, hi
