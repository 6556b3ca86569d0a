"""QPLowLevel: wbc_qp's inverse-dynamics whole-body controller with its gait, 2 ms physics.

The free-base scene of :func:`robots.b1z1.model.build_scene` (torque motors), driven by
:class:`robots.b1z1.wbc.B1Z1WholeBodyController` every physics step. The command goes
to its :class:`wbc_qp.controllers.LeggedManipulatorController` through ``set_command``
once per :meth:`QPLowLevel.step` (same semantics as the kinematic backend: EE deltas in
the command frame accumulate into the target, clipped to the controller's reach set,
and the velocity command is integrated). A QP
that fails (after the solver's cold retry) makes the controller return its safe
torques; the step then reports ``"qp_failed"``.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from hlc.lowlevel.base import ARM_READY, LowLevel, LowLevelCommand, LowLevelStatus
from hlc.lowlevel.command_frame import rz
from hlc.lowlevel.registry import register
from robots.b1z1 import constants as c
from robots.b1z1.model import Scene, build_scene, load_pinocchio, stand_configuration
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp.controllers import LeggedManipulatorController, b1z1_config


def send_command(ctl: LeggedManipulatorController, command: LowLevelCommand) -> None:
    """Give ``command`` to a controller, its accumulated EE target kept in the reach set.

    (The controller projects the target every tick but keeps accumulating: a policy
    pushing out of reach would wind it up.)
    """
    ctl.set_command(
        v_x=command.v_x,
        yaw_rate=command.yaw_rate,
        gripper=command.gripper,
        ee_delta=np.asarray(command.ee_delta),
    )
    ctl.frame.clip_target(ctl.reach)


@register
class QPLowLevel(LowLevel):
    """Whole-body inverse-dynamics QP (Pinocchio + ProxQP) tracking the command.

    Args:
        physics_dt: physics step in [s].
        decimation: physics steps per controller tick (torques held in between); 1 runs
            the QP every physics step, the controller's design rate.
        **controller_config: overrides of :func:`wbc_qp.controllers.b1z1_config`
            (``base_height`` defaults to the stand pose's, ``constants.STAND_BASE_HEIGHT``).
    """

    name = "qp"

    def __init__(self, physics_dt: float = 0.002, decimation: int = 1, **controller_config) -> None:
        if not (np.isfinite(physics_dt) and 0 < physics_dt <= 0.005):
            raise ValueError(f"physics_dt must be in (0, 0.005]; got {physics_dt}")
        if int(decimation) != decimation or not 1 <= decimation <= 4:
            raise ValueError(f"decimation must be an integer in [1, 4]; got {decimation}")
        self.physics_dt = float(physics_dt)
        self.decimation = int(decimation)
        # nominal height: the stand pose's (the preset's 0.50 m would squat 2.8 cm first)
        self.controller_config = {"base_height": c.STAND_BASE_HEIGHT, **controller_config}
        pin_model = load_pinocchio()
        self._pin_model = pin_model
        self.q_stand = stand_configuration(pin_model)
        for name, val in zip(c.ARM_JOINTS, ARM_READY, strict=True):
            self.q_stand[pin_model.joints[pin_model.getJointId(name)].idx_q] = val
        grip = pin_model.joints[pin_model.getJointId(c.GRIPPER_JOINT)].idx_q
        self.q_stand[grip] = c.GRIPPER_OPEN
        self.wbc: B1Z1WholeBodyController | None = None
        self._target = pin.SE3.Identity()

    def build_scene(
        self, terrain: str, table_height: float, object_category: str | None, seed: int
    ) -> Scene:
        """Return the free-base scene of :func:`robots.b1z1.model.build_scene`."""
        return build_scene(terrain, table_height, object_category, seed, timestep=self.physics_dt)

    def bind(self, scene: Scene) -> None:
        """Bind to ``scene``'s model (the controller is built at :meth:`reset`)."""
        m = scene.model
        if scene.bridge.free_q is None:
            raise ValueError("QPLowLevel needs a free-base scene (robots.b1z1.build_scene)")
        self._check_timestep(m)
        self._model = m
        self._bridge = scene.bridge
        self._bind_readouts(scene)
        self.wbc = None

    def reset(
        self,
        data: mujoco.MjData,
        base_xy_yaw: tuple[float, float, float],
        non_full_body: bool = False,
    ) -> None:
        """Stand the robot at ``(x, y, yaw)``, arm ready, gripper open; new controller."""
        x, y, yaw = self._planar_pose(base_xy_yaw)
        q = self.q_stand.copy()
        q[:3] = x, y, float(self._height_at(x, y)) + c.STAND_BASE_HEIGHT
        quat = pin.Quaternion(rz(yaw))
        q[3:7] = quat.x, quat.y, quat.z, quat.w
        self._bridge.to_mujoco(q, qpos=data.qpos, qvel=data.qvel)
        data.ctrl[:] = 0.0
        # a new controller: gait, base reference, footholds and command frame start here
        self.wbc = B1Z1WholeBodyController(
            self._model, non_full_body=non_full_body, q0=q, **self.controller_config
        )
        if self.decimation > 1:  # the glue sets dt to the model's timestep: rebuild
            cfg = b1z1_config(dt=self.physics_dt * self.decimation, **self.controller_config)
            self.wbc.controller = LeggedManipulatorController(self.wbc.robot, cfg, q, non_full_body)
        robot = self.wbc.robot
        self._target = robot.frame_placement(self.wbc.controller.ee.frame_id).copy()
        mujoco.mj_forward(self._model, data)

    def step(
        self, data: mujoco.MjData, command: LowLevelCommand, duration: float
    ) -> LowLevelStatus:
        """Track ``command`` for ``duration`` [s], the QP every physics step."""
        n = self._begin_step(command, duration, self.wbc is not None)
        send_command(self.wbc.controller, command)
        m = self._model
        failures = 0
        projected = False
        k = self.decimation
        for i in range(0, n, k):
            out = self.wbc.step(data)
            if out.status != "ok":
                failures += 1
            mujoco.mj_step(m, data, min(k, n - i))
        if n:
            self._target = out.ee_target
            projected = out.projected
        mujoco.mj_forward(m, data)
        info = {"qp_failures": failures, "projected": projected}
        return self._end_step(data, info, "qp_failed" if failures else "")

    def ee_target(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the controller's (reach-projected) EE target, world: (3,) [m], (3, 3)."""
        return self._target.translation.copy(), self._target.rotation.copy()
