"""FrameTask: track a frame's pose (position and orientation) in world axes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel
from wbc_qp.tasks.task import SE3Target, Task, _as_rows


class FrameTask(SE3Target, Task):
    """Pose task on frame ``frame``: rows ``[x, y, z, rx, ry, rz]`` in world axes.

    The error is ``[p* - p, log3(R* R^T)]``, the Jacobian the frame's
    LOCAL_WORLD_ALIGNED Jacobian (linear velocity of the frame origin, angular velocity).

    Args:
        robot: the robot model (resolves the frame name).
        frame: frame name.
        position_weight: weight of the three position rows (scalar or (3,)).
        orientation_weight: weight of the three orientation rows (scalar or (3,)).
        kp, kd, ik_gain, name: see :class:`Task`.
    """

    rows = slice(0, 6)

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        position_weight: float | np.ndarray = 1.0,
        orientation_weight: float | np.ndarray = 1.0,
        kp: float | np.ndarray = 100.0,
        kd: float | np.ndarray = 20.0,
        ik_gain: float = 10.0,
        name: str = "",
    ) -> None:
        weight = np.concatenate(
            [
                _as_rows("position_weight", position_weight, 3),
                _as_rows("orientation_weight", orientation_weight, 3),
            ]
        )[self.rows]
        super().__init__(weight.size, weight, kp, kd, ik_gain, name or f"frame:{frame}")
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.target = pin.SE3.Identity()

    def set_target(self, target: pin.SE3) -> None:
        """Set the target placement (world frame)."""
        if not isinstance(target, pin.SE3):
            raise ConfigurationError(f"target must be a pinocchio.SE3; got {type(target).__name__}")
        self.target = target.copy()

    def set_target_position(self, position: np.ndarray) -> None:
        """Set the target position (3,) in [m], world frame; the orientation is kept."""
        self.target.translation = position

    def set_target_from_robot(self, robot: RobotModel) -> None:
        """Set the target to the frame's current placement."""
        self.target = robot.frame_placement(self.frame_id).copy()

    def _error6(self, robot: RobotModel) -> np.ndarray:
        current = robot.frame_placement(self.frame_id)
        e = np.empty(6)
        e[:3] = self.target.translation - current.translation
        e[3:] = pin.log3(self.target.rotation @ current.rotation.T)
        return e

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        """Return ``[p* - p, log3(R* R^T)]`` (restricted to this task's rows)."""
        return self._error6(robot)[self.rows]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        """Return the frame Jacobian rows (world axes)."""
        return robot.frame_jacobian(self.frame_id)[self.rows]

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        """Return the frame's classical acceleration at zero joint acceleration."""
        return robot.frame_drift(self.frame_id)[self.rows]

    def fill_acceleration_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """:meth:`Task.fill_acceleration_reference` in one kernel (error, J v, drift)."""
        if not _compiled.ENABLED:
            super().fill_acceleration_reference(robot, J, ref, row)
            return
        drift = robot.frame_drift(self.frame_id)
        v_ff, a_ff = self.target_velocity, self.target_acceleration
        self._fill(robot, J, ref, row, drift, self.kp, self.kd, v_ff, a_ff)

    def fill_velocity_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """:meth:`Task.fill_velocity_reference` in one kernel (error, Jacobian rows)."""
        if not _compiled.ENABLED:
            super().fill_velocity_reference(robot, J, ref, row)
            return
        gain, zero, zero6 = self._ik_rows()
        # the acceleration kernel with kp = ik_gain, kd = 0, drift = 0 and the target
        # velocity as feed-forward: ref = v* + ik_gain e
        self._fill(robot, J, ref, row, zero6, gain, zero, zero, self.target_velocity)

    def _fill(
        self,
        robot: RobotModel,
        J: np.ndarray,
        ref: np.ndarray,
        row: int,
        drift: np.ndarray,
        kp: np.ndarray,
        kd: np.ndarray,
        velocity: np.ndarray,
        acceleration: np.ndarray,
    ) -> None:
        """``ref = acceleration + kp e + kd (velocity - J v) - drift`` in one kernel."""
        fid, target = self.frame_id, self.target
        _kernels.frame_reference(
            robot.frame_jacobian(fid),
            drift,
            robot.v,
            target.translation,
            target.rotation,
            robot.frame_poses(),
            fid,
            kp,
            kd,
            velocity,
            acceleration,
            self.rows.start,
            J,
            ref,
            row,
        )


class FramePositionTask(FrameTask):
    """Position-only task on a frame (rows ``x, y, z``, world axes)."""

    rows = slice(0, 3)

    def __init__(
        self, robot: RobotModel, frame: str, weight: float | np.ndarray = 1.0, **kw
    ) -> None:
        super().__init__(robot, frame, position_weight=weight, orientation_weight=0.0, **kw)


class FrameOrientationTask(FrameTask):
    """Orientation-only task on a frame (rows ``rx, ry, rz``, world axes)."""

    rows = slice(3, 6)

    def __init__(
        self, robot: RobotModel, frame: str, weight: float | np.ndarray = 1.0, **kw
    ) -> None:
        super().__init__(robot, frame, position_weight=0.0, orientation_weight=weight, **kw)
