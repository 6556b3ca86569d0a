"""ComTask: track the centre of mass."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc_qp.model import RobotModel
from wbc_qp.tasks.task import Task


class ComTask(Task):
    """Centre-of-mass position task (rows ``x, y, z``, world frame).

    Args:
        robot: the robot model.
        weight: scalar or (3,) weight.
        kp, kd, ik_gain, name: see :class:`Task`.
    """

    def __init__(
        self,
        robot: RobotModel,
        weight: float | np.ndarray = 1.0,
        kp=100.0,
        kd=20.0,
        ik_gain: float = 10.0,
        name: str = "com",
    ) -> None:
        super().__init__(3, weight, kp, kd, ik_gain, name)
        self.target = np.zeros(3)
        self._a0 = np.zeros(robot.nv)

    def set_target(self, target: np.ndarray) -> None:
        """Set the target CoM position in [m]."""
        self.target = np.asarray(target, dtype=float).reshape(3).copy()

    def _com(self, robot: RobotModel) -> None:
        pin.centerOfMass(robot.model, robot.data, robot.q, robot.v, self._a0)

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        """Return ``c* - c``."""
        self._com(robot)
        return self.target - robot.data.com[0]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        """Return the CoM Jacobian (3 x nv)."""
        return pin.jacobianCenterOfMass(robot.model, robot.data, robot.q, False)

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        """Return the CoM acceleration at zero joint acceleration."""
        self._com(robot)
        return robot.data.acom[0].copy()
