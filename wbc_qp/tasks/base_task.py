"""BaseTask: the floating base's height, orientation and velocity, in the heading frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.model import RobotModel
from wbc_qp.tasks.task import SE3Target, Task, _as_rows


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class BaseTask(SE3Target, Task):
    """Base pose and velocity task, rows ``[forward, lateral, z, roll, pitch, yaw]``.

    Errors and Jacobians are rotated into the *heading frame* (world frame turned by the
    base's yaw), so weights and gains mean forward/lateral/height and roll/pitch/yaw
    whatever the robot's heading. Typical use: low weight on height and pitch so a QP can
    trade them for end-effector reach; position rows tracking a reference integrated from
    a velocity command (``target_velocity`` carries the commanded velocity).

    Args:
        robot: the robot model.
        frame: the base frame name.
        weight: (6,) or scalar weight for ``[fwd, lat, z, roll, pitch, yaw]``.
        kp, kd: gains, (6,) or scalar.
        ik_gain, name: see :class:`Task`.
    """

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        weight: float | np.ndarray = 1.0,
        kp: float | np.ndarray = 100.0,
        kd: float | np.ndarray = 20.0,
        ik_gain: float = 10.0,
        name: str = "base",
    ) -> None:
        super().__init__(6, _as_rows("weight", weight, 6), kp, kd, ik_gain, name)
        self.frame_id = robot.frame_id(frame)
        self.target = pin.SE3.Identity()
        #: target linear and angular velocity in world axes (6,)
        self.target_velocity_world = np.zeros(6)
        self._cache_tick: tuple[int, int] = (0, -1)
        self._heading_t = np.eye(3)
        #: error, target velocity, velocity and drift (world axes) as columns
        self._columns = np.zeros((6, 4))

    def set_target(self, target: pin.SE3, velocity_world: np.ndarray | None = None) -> None:
        """Set the target base placement and (optionally) its world-axes velocity (6,)."""
        self.target = target.copy()
        if velocity_world is not None:
            self.target_velocity_world = np.asarray(velocity_world, dtype=float).reshape(6).copy()

    def _heading(self, robot: RobotModel) -> np.ndarray:
        """Transpose of the heading rotation (cached per robot update)."""
        if self._cache_tick != (id(robot), robot.tick):
            rot = robot.frame_placement(self.frame_id).rotation
            self._heading_t = _rz(float(np.arctan2(rot[1, 0], rot[0, 0]))).T
            self._cache_tick = (id(robot), robot.tick)
        return self._heading_t

    def _rotate(self, robot: RobotModel, x: np.ndarray) -> np.ndarray:
        """Rotate the linear and angular halves of ``x`` (6, ...) into the heading frame."""
        h = self._heading(robot)
        return (h @ x.reshape(2, 3, -1)).reshape(x.shape)

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        """Return the pose error in the heading frame."""
        current = robot.frame_placement(self.frame_id)
        e = np.empty(6)
        e[:3] = self.target.translation - current.translation
        e[3:] = pin.log3(self.target.rotation @ current.rotation.T)
        self.target_velocity = self._rotate(robot, self.target_velocity_world)
        return self._rotate(robot, e)

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        """Return the base frame Jacobian rotated into the heading frame."""
        return self._rotate(robot, robot.frame_jacobian(self.frame_id))

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        """Return the base drift acceleration in the heading frame."""
        return self._rotate(robot, robot.frame_drift(self.frame_id))

    def acceleration_reference(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(J, ref)`` in the heading frame (see :class:`Task`).

        The same as the base class's, with the world-axes error, target velocity, measured
        velocity and drift rotated into the heading frame in one product.
        """
        current = robot.frame_placement(self.frame_id)
        J_world = robot.frame_jacobian(self.frame_id)
        cols = self._columns
        cols[:3, 0] = self.target.translation - current.translation
        cols[3:, 0] = pin.log3(self.target.rotation @ current.rotation.T)
        cols[:, 1] = self.target_velocity_world
        np.matmul(J_world, robot.v, out=cols[:, 2])
        cols[:, 3] = robot.frame_drift(self.frame_id)
        h = self._heading(robot)
        e, v_target, v, drift = (h @ cols.reshape(2, 3, 4)).reshape(6, 4).T
        self.target_velocity = v_target
        ref = self.target_acceleration + self.kp * e + self.kd * (v_target - v) - drift
        return (h @ J_world.reshape(2, 3, -1)).reshape(6, -1), ref

    def fill_acceleration_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """:meth:`acceleration_reference` into ``J``/``ref`` rows ``row .. row + 6``."""
        if not _compiled.ENABLED:
            super().fill_acceleration_reference(robot, J, ref, row)
            return
        drift = robot.frame_drift(self.frame_id)
        self._fill(robot, J, ref, row, drift, self.kp, self.kd, self.target_acceleration)

    def fill_velocity_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """:meth:`velocity_reference` into ``J``/``ref`` rows ``row .. row + 6``."""
        if not _compiled.ENABLED:
            super().fill_velocity_reference(robot, J, ref, row)
            return
        gain, zero, zero6 = self._ik_rows()
        # the acceleration kernel with kp = ik_gain, kd = 0, drift = 0; its feed-forward
        # is the heading-frame target velocity itself, which the kernel fills first
        self._fill(robot, J, ref, row, zero6, gain, zero, None)

    def _fill(
        self,
        robot: RobotModel,
        J: np.ndarray,
        ref: np.ndarray,
        row: int,
        drift: np.ndarray,
        kp: np.ndarray,
        kd: np.ndarray,
        acceleration: np.ndarray | None,
    ) -> None:
        """Fill the heading-frame reference in one kernel (``acceleration`` None: ``v*``)."""
        fid, target = self.frame_id, self.target
        vt = np.empty(6)
        _kernels.base_reference(
            robot.frame_jacobian(fid),
            drift,
            robot.v,
            target.translation,
            target.rotation,
            robot.frame_poses(),
            fid,
            kp,
            kd,
            self.target_velocity_world,
            vt if acceleration is None else acceleration,
            J,
            ref,
            row,
            vt,
        )
        self.target_velocity = vt
