"""PostureTask: pull the joints toward a reference configuration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.model import RobotModel
from wbc_qp.tasks.task import Task


class PostureTask(Task):
    """Joint posture task over the non-base velocity coordinates.

    Rows are the joint dofs (``nv - 6`` for a floating base, ``nv`` for a fixed one); the
    error is ``pin.difference(q, q*)`` on those dofs.

    Args:
        robot: the robot model.
        weight: scalar or per-joint-dof weight.
        kp, kd, ik_gain, name: see :class:`Task`.
    """

    def __init__(
        self,
        robot: RobotModel,
        weight: float | np.ndarray = 1.0,
        kp: float | np.ndarray = 50.0,
        kd: float | np.ndarray = 10.0,
        ik_gain: float = 5.0,
        name: str = "posture",
    ) -> None:
        n = robot.nv - robot.n_base
        super().__init__(n, weight, kp, kd, ik_gain, name)
        self.target = pin.neutral(robot.model)
        self._J = np.zeros((n, robot.nv))
        self._J[:, robot.n_base :] = np.eye(n)
        self._drift = np.zeros(n)
        self._n_base = robot.n_base

    def set_target(self, q: np.ndarray) -> None:
        """Set the reference configuration (full ``q``; the base part is ignored)."""
        self.target = np.asarray(q, dtype=float).copy()

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        """Return ``q* (-) q`` on the joint dofs."""
        return pin.difference(robot.model, robot.q, self.target)[self._n_base :]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        """Return the selection of the joint dofs."""
        return self._J

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        """Return zeros: joint coordinates have no drift."""
        return self._drift

    def fill_acceleration_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """:meth:`Task.fill_acceleration_reference` with the selection written directly."""
        if not _compiled.ENABLED:
            super().fill_acceleration_reference(robot, J, ref, row)
            return
        v_ff, a_ff = self.target_velocity, self.target_acceleration
        self._fill(robot, J, ref, row, self.kp, self.kd, v_ff, a_ff)

    def fill_velocity_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """:meth:`Task.fill_velocity_reference` in one kernel (the joint selection rows)."""
        if not _compiled.ENABLED:
            super().fill_velocity_reference(robot, J, ref, row)
            return
        gain, zero, _ = self._ik_rows()
        self._fill(robot, J, ref, row, gain, zero, zero, self.target_velocity)

    def _fill(
        self,
        robot: RobotModel,
        J: np.ndarray,
        ref: np.ndarray,
        row: int,
        kp: np.ndarray,
        kd: np.ndarray,
        velocity: np.ndarray,
        acceleration: np.ndarray,
    ) -> None:
        """``ref = acceleration + kp e + kd (velocity - v)`` on the joint rows, one kernel."""
        _kernels.posture_reference(
            self.compute_error(robot),
            robot.v,
            self._n_base,
            kp,
            kd,
            velocity,
            acceleration,
            J,
            ref,
            row,
        )
