"""The B1 + Z1 whole-body QP controller in a MuJoCo scene (glue between robots and wbc_qp)."""

from __future__ import annotations

import mujoco
import numpy as np

from robots.b1z1 import constants as c
from robots.b1z1.model import load_pinocchio, stand_configuration
from robots.bridge import StateBridge
from wbc_qp.controllers import ControlOutput, LeggedManipulatorController, b1z1_config
from wbc_qp.model import RobotModel


class B1Z1WholeBodyController:
    """Run :class:`wbc_qp.controllers.LeggedManipulatorController` on a MuJoCo B1 + Z1.

    Args:
        mj_model: a compiled B1 + Z1 model (``robot_spec`` or ``build_scene``).
        non_full_body: lock base height and pitch (the paper's ablation).
        q0: initial Pinocchio configuration (default: the stand pose).
        **config: overrides of :func:`wbc_qp.controllers.b1z1_config`.
    """

    def __init__(
        self,
        mj_model: mujoco.MjModel,
        non_full_body: bool = False,
        q0: np.ndarray | None = None,
        **config,
    ) -> None:
        pin_model = load_pinocchio()
        self.bridge = StateBridge(pin_model, mj_model)
        self.robot = RobotModel(pin_model, actuated_joints=c.ACTUATED_JOINTS)
        q0 = stand_configuration(pin_model) if q0 is None else q0
        cfg = b1z1_config(dt=float(mj_model.opt.timestep), **config)
        self.controller = LeggedManipulatorController(self.robot, cfg, q0, non_full_body)
        # the actuated torques straight into ctrl (ctrl_from_tau's mapping, one step)
        self._ctrl_idx, self._tau_idx, self._ctrl_zero = self.bridge.actuated_ctrl_map(
            self.robot.actuated_v
        )
        #: (data, data.qpos, data.qvel, data.ctrl) of the last step's ``data``: views of its
        #: buffers, which stay where they are while it lives (each attribute read makes a
        #: new array object)
        self._views: tuple | None = None

    def step(self, data: mujoco.MjData) -> ControlOutput:
        """Compute torques from ``data``'s state and write them into ``data.ctrl``."""
        views = self._views
        if views is None or views[0] is not data:
            views = self._views = (data, data.qpos, data.qvel, data.ctrl)
        q, v = self.bridge.to_pinocchio(views[1], views[2])
        out = self.controller.compute(q, v)
        ctrl = views[3]
        ctrl[self._ctrl_idx] = out.tau[self._tau_idx]
        if self._ctrl_zero.size:
            ctrl[self._ctrl_zero] = 0.0
        return out
