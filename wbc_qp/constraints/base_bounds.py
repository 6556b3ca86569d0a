"""BaseBounds: keep base height and pitch within bounds, as acceleration inequalities."""

from __future__ import annotations

import math

import numpy as np

from wbc_qp import _compiled, _kernels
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
        #: rows a caller may drop when the QP is infeasible: the heights (base origin,
        #: knees, hips), not the pitch
        self.relaxable_rows = np.array([0, *range(2, 2 + len(self.height_ids))], dtype=int)
        self._limits_of: tuple = ()
        self._lo_b = self._hi_b = np.zeros(0)
        fids = [fid for fid, _, _ in self.height_ids]
        #: rows of the height frames' support masks (which joints move each frame)
        self._masks = np.array([robot.support_mask(f) for f in fids]).reshape(len(fids), robot.nv)
        #: the height frames' ids, positions and z drifts for the kernel
        self._fids = np.array(fids, dtype=np.int64)
        self._P, self._dz = np.empty((len(fids), 3)), np.empty(len(fids))

    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds per row, rebuilt only when the attributes change."""
        key = (self.height, self.pitch, tuple(self.height_ids))
        if key != self._limits_of:
            self._lo_b = np.array([self.height[0], self.pitch[0]] + [f[1] for f in self.height_ids])
            self._hi_b = np.array([self.height[1], self.pitch[1]] + [f[2] for f in self.height_ids])
            self._limits_of = key
        return self._lo_b, self._hi_b

    def num_rows(self, robot: RobotModel) -> int:
        """Return the number of rows of :meth:`rows` (height, pitch, the height frames)."""
        return 2 + len(self.height_ids)

    def fill_rows(
        self, robot: RobotModel, C: np.ndarray, lo: np.ndarray, hi: np.ndarray, row: int
    ) -> None:
        """Write :meth:`rows` into ``C[row:row + k, :nv]``, ``lo``, ``hi`` (k = num_rows)."""
        if not _compiled.ENABLED:
            k = self.num_rows(robot)
            C[row : row + k, : robot.nv], lo[row : row + k], hi[row : row + k] = self.rows(robot)
            return
        lo_b, hi_b = self._limits()
        _kernels.base_bounds_from_poses(  # placements read from the pose array
            robot.frame_poses(),
            self.frame_id,
            self._fids,
            robot.frame_jacobian(self.frame_id),
            robot.frame_drift(self.frame_id),
            robot.data.J,
            robot.joint_jacobian_rates(),
            self._masks,
            robot.v,
            self.horizon,
            lo_b,
            hi_b,
            self._P,
            self._dz,
            C,
            lo,
            hi,
            row,
        )

    def rows(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(C_a, lo, hi)``: rows base height, pitch, then each height frame.

        The height frames' rows are the z rows of their world-aligned point Jacobians,
        built at once from Pinocchio's joint Jacobians: a point ``p`` moves at
        ``v_j + w_j x p`` per joint column ``j`` of its support, so its z row is
        ``J_z + p_y J_wx - p_x J_wy`` on the support's columns.
        """
        placement = robot.frame_placement(self.frame_id)
        r00, r10, r20 = placement.rotation[:, 0].tolist()
        yaw = math.atan2(r10, r00)
        c, s = math.cos(yaw), math.sin(yaw)
        J = robot.frame_jacobian(self.frame_id)
        drift = robot.frame_drift(self.frame_id)
        k = 2 + len(self.height_ids)
        C = np.empty((k, robot.nv))
        d = np.empty(k)
        value = np.empty(k)
        # heading-frame y axis (pitch axis) in world axes
        C[0] = J[2]
        np.dot((-s, c), J[3:5], out=C[1])
        d[0] = drift[2]
        d[1] = -s * drift[3] + c * drift[4]
        # pitch of the base in the heading frame (first column of R_z(yaw)^T R)
        h0, h1 = c * r00 + s * r10, -s * r00 + c * r10
        value[0] = placement.translation[2]
        value[1] = math.atan2(-r20, math.hypot(h0, h1))
        if k > 2:
            oMf, data = robot.data.oMf, robot.data
            p = np.array([oMf[fid].translation for fid, _, _ in self.height_ids])
            Jw = data.J
            rows = C[2:]
            np.multiply(p[:, 1:2], Jw[3], out=rows)
            rows -= p[:, 0:1] * Jw[4]
            rows += Jw[2]
            rows *= self._masks
            value[2:] = p[:, 2]
            for i, (fid, _, _) in enumerate(self.height_ids, start=2):
                d[i] = robot.frame_drift(fid)[2]
        vel = C @ robot.v
        h = self.horizon
        lo_b, hi_b = self._limits()
        lo = 2.0 * (lo_b - value - vel * h) / h**2 - d
        hi = 2.0 * (hi_b - value - vel * h) / h**2 - d
        crossed = lo > hi
        if crossed.any():  # bounds set crossed: keep the row feasible, the looser of the two
            lo[crossed], hi[crossed] = hi[crossed], lo[crossed]
        return C, lo, hi
