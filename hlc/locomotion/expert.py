"""QPExpert: wbc_qp's whole-body QP controller as the teacher of the learned low level.

It runs :class:`wbc_qp.controllers.LeggedManipulatorController` at the policy's
50 Hz (``dt = control_dt``: its gait, base reference and swing trajectories advance one
policy tick per call) on the state of an :class:`~hlc.lowlevel.rl.RLLowLevel` scene and
turns its joint torques into the PD targets that give them at that instant,

    target = q + (tau + kd * qdot) / kp        (MuJoCo: force = kp (target - q) - kd qdot)

so the label is the action the policy should output. Driven this way, with its targets
held by PD for a policy period, the controller itself walks the 5 ms PD scene (0.3 m/s:
mean 0.30 m/s, RMS error 0.03 m/s; ``tests/hlc/test_locomotion.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hlc.lowlevel.rl import RLLowLevel
from robots.b1z1 import constants as c
from robots.b1z1.model import load_pinocchio
from robots.bridge import StateBridge
from wbc_qp.controllers import LeggedManipulatorController, b1z1_config
from wbc_qp.model import RobotModel


class QPExpert:
    """The QP controller labelling an :class:`RLLowLevel`'s states (see the module doc).

    Args:
        lowlevel: a bound and reset backend (its scene, gains and EE target are used).
        data: its simulation, at the state the controller starts from.
    """

    def __init__(self, lowlevel: RLLowLevel, data: mujoco.MjData) -> None:
        m = lowlevel.mj_model
        if m is None:
            raise RuntimeError("bind() and reset() the low level before building the expert")
        self.lowlevel = lowlevel
        self.bridge = StateBridge(load_pinocchio(), m)
        q0, _ = self.bridge.to_pinocchio(data.qpos, data.qvel)
        self.robot = RobotModel(self.bridge.pin_model, actuated_joints=c.ACTUATED_JOINTS)
        cfg = b1z1_config(dt=lowlevel.control_dt, base_height=c.STAND_BASE_HEIGHT)
        self.controller = LeggedManipulatorController(self.robot, cfg, q0, False)
        act = np.array([m.actuator(j).id for j in c.ACTUATED_JOINTS[:18]])
        self.kp = m.actuator_gainprm[act, 0].copy()
        self.kd = -m.actuator_biasprm[act, 2].copy()
        self.failures = 0

    def label(self, data: mujoco.MjData, v_x: float, yaw_rate: float) -> np.ndarray:
        """Command the controller, tick it once and return its PD targets (18,) [rad].

        The EE target is the low level's (its heading-frame ``ee_rel``), so expert and
        policy reach for the same pose.
        """
        ctl = self.controller
        ctl.set_command(v_x=v_x, yaw_rate=yaw_rate, ee_target=self.lowlevel.ee_rel)
        q, v = self.bridge.to_pinocchio(data.qpos, data.qvel)
        out = ctl.compute(q, v)
        self.failures += out.status != "ok"
        q_joints, v_joints = self.lowlevel.joint_state(data)
        qj, vj = q_joints[:18], v_joints[:18]
        return qj + (out.tau[:18] + self.kd * vj) / self.kp
