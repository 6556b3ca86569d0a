"""A plain joint PD that holds the B1 + Z1 at its stand pose (demo and tests)."""

from __future__ import annotations

import mujoco
import numpy as np

from robots.b1z1 import constants as c


class StandPD:
    """Joint-space PD to the ``stand`` keyframe's joint angles, torques clipped at limits.

    Args:
        model: a compiled B1 + Z1 scene with a ``stand`` keyframe.
        kp_leg, kd_leg: leg gains in [N m/rad] and [N m s/rad].
        kp_arm, kd_arm: arm and gripper gains.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        kp_leg: float = 300.0,
        kd_leg: float = 8.0,
        kp_arm: float = 60.0,
        kd_arm: float = 3.0,
    ) -> None:
        joints = model.actuator_trnid[:, 0]
        self.qadr = model.jnt_qposadr[joints]
        self.vadr = model.jnt_dofadr[joints]
        names = [model.joint(j).name for j in joints]
        is_leg = np.array([n in c.LEG_JOINTS for n in names])
        self.kp = np.where(is_leg, kp_leg, kp_arm)
        self.kd = np.where(is_leg, kd_leg, kd_arm)
        self.target = model.key(c.STAND_KEY).qpos[self.qadr].copy()
        self.low, self.high = model.actuator_ctrlrange.T

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        """Return the clipped torques for ``data``'s state (also written to ``data.ctrl``)."""
        tau = self.kp * (self.target - data.qpos[self.qadr]) - self.kd * data.qvel[self.vadr]
        data.ctrl[:] = np.clip(tau, self.low, self.high)
        return data.ctrl
