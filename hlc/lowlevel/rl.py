"""RLLowLevel: the learned whole-body locomotion policy as a low-level backend (``rl``).

The scene and the arm are :class:`~hlc.lowlevel.non_phased.NonPhasedLowLevel`'s: the
free-base B1 + Z1 with MuJoCo position-PD actuators (the policy's gains), physics at the
policy's ``physics_dt`` (5 ms), the EE target held in the measured base's heading frame
and moved by the command's EE deltas. Every ``control_dt`` (50 Hz) it

1. advances its :class:`~hlc.locomotion.GaitClock` under the command (the stand/trot
   schedule of wbc_qp's controller, which the policy was trained to follow) and its
   :class:`~hlc.locomotion.base_tracker.BaseTracker` (the controller's base pose
   reference, whose error the controller's torques answer),
2. builds the observation of :mod:`hlc.locomotion.observations` (proprioception, the
   command, the EE target in the base frame, the clock, its last action),
3. runs the :class:`~hlc.locomotion.LocomotionPolicy` and sets the PD targets: legs
   from the policy; the arm from the policy (``full`` variant) or from wbc_qp's
   differential IK toward the EE target (``legs`` variant),

then steps the physics. The high level drives it with the same 9-D
:class:`~hlc.lowlevel.base.LowLevelCommand` as the ``kinematic`` and ``qp`` backends.
The checkpoint's observation layout is checked on load (a mismatch is refused naming
the terms).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from hlc.locomotion.base_tracker import BaseTracker
from hlc.locomotion.gait_clock import GaitClock
from hlc.locomotion.observations import ACTION_SCALE, build_observation
from hlc.locomotion.policy import LocomotionPolicy, load_policy
from hlc.lowlevel.base import ARM_READY, LowLevel, LowLevelCommand, LowLevelStatus
from hlc.lowlevel.non_phased import NonPhasedLowLevel, leg_stand
from hlc.lowlevel.registry import register
from robots.b1z1 import constants as c
from wbc_qp.locomotion import GaitSwitch

#: The shipped checkpoint the ``rl`` backend loads by default.
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "assets" / "locomotion" / "legs.pt"


def default_pose() -> np.ndarray:
    """Return the legs' stand pose and the arm's ready pose (18,) [rad]."""
    return np.concatenate((leg_stand(), ARM_READY))


@register
class RLLowLevel(NonPhasedLowLevel):
    """The learned locomotion policy tracking the 9-D command (see the module doc).

    Args:
        checkpoint: a :class:`LocomotionPolicy` checkpoint (default: the shipped
            :data:`DEFAULT_CHECKPOINT`).
        policy: a policy object instead of a checkpoint (training uses this).
        physics_dt: physics step in [s] (default: the policy's training step); the policy
            period must be a multiple of it.
    """

    name = "rl"
    action_dim = LowLevel.action_dim
    command_from_action = LowLevel.command_from_action
    hold_command = LowLevel.hold_command

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        policy: LocomotionPolicy | None = None,
        physics_dt: float | None = None,
    ) -> None:
        if policy is None:
            policy = load_policy(DEFAULT_CHECKPOINT if checkpoint is None else checkpoint)
        elif checkpoint is not None:
            raise ValueError("give either checkpoint or policy, not both")
        if not isinstance(policy, LocomotionPolicy):
            raise TypeError(f"policy must be a LocomotionPolicy; got {type(policy).__name__}")
        g = policy.gains
        super().__init__(
            physics_dt=policy.physics_dt if physics_dt is None else physics_dt,
            ik_dt=policy.control_dt,
            kp_leg=g["kp_leg"],
            kd_leg=g["kd_leg"],
            kp_arm=g["kp_arm"],
            kd_arm=g["kd_arm"],
        )
        self.policy = policy
        self.variant = policy.variant
        self.control_dt = policy.control_dt
        self.default = default_pose()
        self.clock = GaitClock()
        self.tracker = BaseTracker()
        self.last_action = np.zeros(policy.action_dim)
        self.command = (0.0, 0.0)
        self.ref_error = np.zeros(3)

    # ------------------------------------------------------------------ contract
    def bind(self, scene) -> None:
        """Bind to a scene of :meth:`build_scene`."""
        super().bind(scene)
        self._foot_sites = np.array([self._model.site(f).id for f in c.FOOT_FRAMES])

    def reset(
        self,
        data: mujoco.MjData,
        base_xy_yaw: tuple[float, float, float],
        non_full_body: bool = False,
    ) -> None:
        """Stand at ``(x, y, yaw)``; the clock restarts standing, the last action is zero.

        ``non_full_body`` is accepted for the interface and ignored (the policy has no
        locked-base mode).
        """
        super().reset(data, base_xy_yaw, non_full_body)
        self.clock = GaitClock()
        self.tracker = BaseTracker()
        pos, yaw = self._base_pos_yaw(data)
        self.tracker.reset(pos, yaw, data.site_xpos[self._foot_sites])
        self.ref_error = np.zeros(3)
        self.last_action = np.zeros(self.policy.action_dim)
        self.command = (0.0, 0.0)

    def step(
        self, data: mujoco.MjData, command: LowLevelCommand, duration: float
    ) -> LowLevelStatus:
        """Track ``command`` for ``duration`` [s], the policy every ``control_dt``."""
        n = self._begin_step(command, duration, self._model is not None)
        self.move_ee_target(command.ee_delta)
        self.command = (command.v_x, command.yaw_rate)
        goal = c.GRIPPER_CLOSED if command.close_gripper else c.GRIPPER_OPEN
        failures = done = 0
        while done < n:
            k = min(self._k, n - done)
            self.clock.update(*self.command, self.control_dt)
            self.track_reference(data)
            action = self.policy.act(self.observe(data))
            failures += not self.apply(data, action)
            self.ramp_gripper(data, goal, k)
            mujoco.mj_step(self._model, data, k)
            done += k
        mujoco.mj_forward(self._model, data)
        self._heading = self._heading_of(self._trunk(data))
        return self._end_step(data, {"ik_failures": failures}, "ik_failed" if failures else "")

    # ------------------------------------------------------------------ policy tick parts
    def _base_pos_yaw(self, data: mujoco.MjData) -> tuple[np.ndarray, float]:
        b = self._base_body
        r = data.xmat[b]
        return data.xpos[b].copy(), float(np.arctan2(r[3], r[0]))

    def track_reference(self, data: mujoco.MjData, gaits: GaitSwitch | None = None) -> np.ndarray:
        """Advance the base reference one tick, anchored while ``gaits`` stands.

        ``gaits``: the gait switch whose schedule counts (default this backend's clock's;
        DAgger passes the expert controller's ``gait_switch``).
        """
        standing = (self.clock.switch if gaits is None else gaits).standing
        pos, yaw = self._base_pos_yaw(data)
        self.ref_error = self.tracker.update(
            self.control_dt, *self.command, pos, yaw, data.site_xpos[self._foot_sites], standing
        )
        return self.ref_error

    def observe(self, data: mujoco.MjData, clock: np.ndarray | None = None) -> np.ndarray:
        """Return the policy observation of ``data`` (``data`` forwarded or just stepped).

        ``clock``: clock features to use instead of this backend's clock (an expert's).
        """
        trunk = self._trunk(data)
        self._heading = self._heading_of(trunk)
        target = trunk.actInv(self._heading * self.ee_rel)
        lin, ang = self.base_velocity(data)
        ee_error = None
        if self.variant == "full":
            p, r = self.ee_pose(data)
            ee = trunk.actInv(pin.SE3(r, p))
            ee_error = np.concatenate(
                (target.translation - ee.translation, pin.log3(target.rotation @ ee.rotation.T))
            )
        q = data.qpos[self._qadr[:18]] - self.default
        v = data.qvel[self._vadr[:18]]
        return build_observation(
            self.variant,
            trunk.rotation,
            lin,
            ang,
            q,
            v,
            self.last_action,
            self.command,
            self.ref_error,
            (target.translation, target.rotation),
            self.clock.features() if clock is None else clock,
            ee_error,
        )

    def apply(self, data: mujoco.MjData, action: np.ndarray) -> bool:
        """Set the PD targets of a normalized action; return False if the arm IK failed."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.policy.action_dim,):
            raise ValueError(f"action must have shape ({self.policy.action_dim},); got {a.shape}")
        self.last_action = a.copy()
        data.ctrl[self._act_leg] = self.default[:12] + ACTION_SCALE * a[:12]
        if self.variant == "full":
            data.ctrl[self._act_arm] = self.default[12:] + ACTION_SCALE * a[12:18]
            return True
        return self._ik_tick(data)

    def targets_to_action(self, targets: np.ndarray) -> np.ndarray:
        """Return the normalized action of joint targets (12 or 18,) [rad]."""
        t = np.asarray(targets, dtype=float)
        return (t - self.default[: t.size]) / ACTION_SCALE
