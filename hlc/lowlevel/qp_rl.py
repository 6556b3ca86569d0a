"""QPRLLowLevel: wbc_qp's QP controller with the learned policy as fallback (``qp+rl``).

One scene, the ``rl`` backend's (position-PD actuators) at the QP's 2 ms step. Both
controllers produce PD targets for the 18 leg and arm joints:

- **QP mode**: :class:`wbc_qp.controllers.LeggedManipulatorController` every physics
  step, its torques written as the targets that give them exactly at that step
  (``target = q + (tau + kd qdot) / kp``): the ``qp`` backend's controller, same rate.
- **RL mode**: the :class:`~hlc.lowlevel.rl.RLLowLevel` policy every 20 ms (legs; the
  arm on its IK or the policy, as the checkpoint's variant says), PD in MuJoCo.

**Switching to RL** happens at the first physics step where one of these fires:

1. the QP fails (``status == "qp_failed"``, after its cold retry and relaxations), or
   needed its deepest relaxation (``relaxed >= RELAX_SWITCH``: joint limits dropped) for
   :data:`RELAX_TICKS` ticks in a row. A command that changes abruptly makes the QP
   relax for a few ticks and recover: in 60 episodes of the shipped student with its
   raw (unfiltered) commands, training objects, protocol seed 1234, 546 such runs, 99 %
   of them <= 8 ticks, one >= 15; switching on each (as before) handed over 114 times
   and 43 episodes fell. Before a QP failure on a low-friction floor the runs are
   longer (22 ticks, then a stumble, in one of three 30 s runs);
2. the stumble rule (rough terrain, pushes): the trunk's roll/pitch rate exceeds
   :data:`STUMBLE_RATE` or its tilt exceeds :data:`STUMBLE_TILT`;
3. only with ``slip_rule=True`` (off by default): a foot the gait has in stance (force
   ramp complete) moves faster than :data:`SLIP_SPEED` horizontally for
   :data:`SLIP_STEPS` consecutive steps (stance feet of the QP walking the plane stay
   below 0.035 m/s).

Rules 2 and 3 wait :data:`RULE_GRACE` after a reset or a handover.

Why the slip rule is off: in the loco-manipulation task the QP's stance feet slide often
and far while the arm reaches and pushes (60 episodes of the shipped student, training
objects, protocol seed 1234, command filter 0.28 s, the rule recording but not
switching: 253 slides over :data:`SLIP_SPEED`, 36 of them >= 20 steps, the longest
96 steps and 0.39 m) and the QP keeps its feet (no fall). Switching on them hands a
robot with its arm stretched out to a policy trained without such loads: on the
evaluation protocol each of the 13 falls of 60 episodes came after a slip handover (the
QP alone: none). The slides that precede a fall on a low-friction floor (x0.3) are no
shorter than these, so no threshold tells the two apart; there the rule saved one of
three 30 s runs of random walking commands (seeds 0, 3, 4: the rule off, seed 3 falls).

The policy takes over the QP's gait schedule (its clock continues the controller's
stand/trot phase) and its EE target.

**Switching back to QP** when it is safe: at least :data:`MIN_RL_TIME` in RL mode, the
last :data:`CALM_TIME` calm (roll/pitch rate and tilt below half the stumble rule's; the
slip rule is not used here: the policy's feet slide briefly at touch-down), all four
feet scheduled in contact, and a fresh controller built at the current
state solves its QP without relaxation. The new controller continues the policy's gait
schedule and EE target.

**Smooth handover**: for :data:`BLEND_TIME` after a switch the targets are blended
linearly from the old controller's (the last QP targets, held; or the policy's, still
running) to the new one's: the per-step change of an actuator's force near a handover
stays below :data:`HANDOVER_FORCE_STEP` (each handover's largest is in
:attr:`QPRLLowLevel.handover_log`; ``tests/hlc/test_qp_rl.py`` checks it).

:meth:`QPRLLowLevel.inject_qp_failure` makes the QP report failure for a while (fault
injection for tests and benchmarks).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from hlc.lowlevel.base import LowLevelCommand, LowLevelStatus
from hlc.lowlevel.qp import send_command
from hlc.lowlevel.registry import register
from hlc.lowlevel.rl import RLLowLevel
from robots.b1z1 import constants as c
from robots.b1z1.model import load_pinocchio
from robots.bridge import StateBridge
from wbc_qp.controllers import LeggedManipulatorController, b1z1_config
from wbc_qp.model import RobotModel

#: Relaxation level at or above which a QP solution counts as a failure (2: the joint
#: limits had to be dropped).
RELAX_SWITCH = 2
#: Consecutive ticks at that relaxation before it counts (see the module doc).
RELAX_TICKS = 15
#: Slip rule: horizontal speed [m/s] of a scheduled-stance foot, held for SLIP_STEPS steps.
SLIP_SPEED = 0.35
SLIP_STEPS = 5
#: Stumble rule: trunk roll/pitch rate [rad/s] or tilt [rad].
STUMBLE_RATE = 2.0
STUMBLE_TILT = 0.35
#: The slip and stumble rules are off for this long after a reset or a handover [s]
#: (the robot settles onto its feet after a reset: feet move at up to ~0.85 m/s).
RULE_GRACE = 0.3
#: Switching back: least time in RL mode, calm time needed [s].
MIN_RL_TIME = 1.0
CALM_TIME = 0.5
#: Duration [s] of the linear target blend at a handover.
BLEND_TIME = 0.1
#: Window [s] after a handover over which its largest per-step force change is taken.
FORCE_WINDOW = 0.1
#: Documented bound [N m] on any actuator's force change between two physics steps in
#: the FORCE_WINDOW after a handover: no larger than the policy's own 50 Hz target
#: updates (kp 300) plus a quarter. Measured with the shipped policy
#: (``python benchmarks/bench_handover.py``: plane, four walk/turn/stand commands, a
#: 0.3 s injected QP failure each): 0-103 N m with the 0.1 s blend, 24-139 N m without it;
#: for scale, the QP's own steps change by up to ~20 N m and the policy's own target
#: updates by up to ~120 N m in steady walking.
HANDOVER_FORCE_STEP = 150.0


@register
class QPRLLowLevel(RLLowLevel):
    """The QP with the learned fallback (see the module doc).

    Args:
        checkpoint: the fallback policy's checkpoint (default: the shipped one).
        physics_dt: physics step in [s] (the QP runs every step).
        blend_time: duration [s] of the target blend at a handover (0: switch at once).
        slip_rule: also hand over when a stance foot slides (rule 3 of the module doc).
        **controller_config: overrides of :func:`wbc_qp.controllers.b1z1_config`.
    """

    name = "qp+rl"

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        physics_dt: float = 0.002,
        blend_time: float = BLEND_TIME,
        slip_rule: bool = False,
        **controller_config,
    ) -> None:
        super().__init__(checkpoint, physics_dt=physics_dt)
        if not (np.isfinite(blend_time) and 0.0 <= blend_time <= 1.0):
            raise ValueError(f"blend_time must be in [0, 1] s; got {blend_time}")
        if not isinstance(slip_rule, bool):
            raise ValueError(f"slip_rule must be True or False; got {slip_rule!r}")
        self.blend_time = float(blend_time)
        self.slip_rule = slip_rule
        self.controller_config = {"base_height": c.STAND_BASE_HEIGHT, **controller_config}
        self._pin = load_pinocchio()
        self.robot = RobotModel(self._pin, actuated_joints=c.ACTUATED_JOINTS)
        self.qp: LeggedManipulatorController | None = None
        self.mode = "qp"
        self.handover_log: list[dict] = []
        self._inject_until = -1.0

    # ------------------------------------------------------------------ contract
    def bind(self, scene) -> None:
        """Bind to a scene of :meth:`build_scene`."""
        super().bind(scene)
        m = self._model
        self._bridge = StateBridge(self._pin, m)
        act = np.array([m.actuator(j).id for j in c.ACTUATED_JOINTS[:18]])
        self._act18 = act
        self._kp = m.actuator_gainprm[act, 0].copy()
        self._kd = -m.actuator_biasprm[act, 2].copy()
        lo, hi = m.actuator_forcerange[act].T
        self._tau_lim = np.minimum(-lo, hi)
        self._feet = [m.site(f).id for f in c.FOOT_FRAMES]  # sites at the foot centres

    def reset(
        self,
        data: mujoco.MjData,
        base_xy_yaw: tuple[float, float, float],
        non_full_body: bool = False,
    ) -> None:
        """Stand at ``(x, y, yaw)`` in QP mode with a new controller."""
        super().reset(data, base_xy_yaw, non_full_body)
        self._non_full_body = bool(non_full_body)
        self.qp = self._new_controller(data)
        self.mode = "qp"
        self.handover_log = []
        self._t = 0.0
        self._mode_since = 0.0
        self._calm_since = 0.0
        self._slip = 0
        self._relaxed_ticks = 0
        self._blend_from: np.ndarray | None = None
        self._blend_start = -1.0
        self._targets = data.ctrl[self._act18].copy()
        # the controller was built at this state: its EE frame is the initial target
        self._qp_target = self.robot.frame_placement(self.qp.ee.frame_id).copy()
        self._last_force = data.actuator_force[self._act18].copy()
        self._inject_until = -1.0
        self._tick_in = 0

    def step(
        self, data: mujoco.MjData, command: LowLevelCommand, duration: float
    ) -> LowLevelStatus:
        """Track ``command`` for ``duration`` [s] in QP or RL mode, switching by the rules."""
        n = self._begin_step(command, duration, self.qp is not None)
        self.command = (command.v_x, command.yaw_rate)
        goal = c.GRIPPER_CLOSED if command.close_gripper else c.GRIPPER_OPEN
        send_command(self.qp, command)
        self.move_ee_target(command.ee_delta)
        failures = switches = 0
        m = self._model
        for _ in range(n):
            if self.mode == "qp":
                ok, reason = self._qp_step(data)
                if not ok:
                    failures += reason == "qp_failed"
                    self._to_rl(data, reason)
                    switches += 1
            if self.mode == "rl":
                self._rl_step(data)
                if self._safe_to_return(data):
                    if self._to_qp(data):
                        switches += 1
            self._blend(data)
            self.ramp_gripper(data, goal, 1)
            mujoco.mj_step(m, data)
            self._t += self.physics_dt
            self._track_force(data)
        mujoco.mj_forward(m, data)
        self._heading = self._heading_of(self._trunk(data))
        info = {"qp_failures": failures, "switches": switches, "mode": self.mode}
        return self._end_step(data, info, "qp_failed" if failures else "")

    def ee_target(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the active controller's EE target in the world: (3,) [m], (3, 3)."""
        if self.mode == "qp":
            t = self._qp_target
            return t.translation.copy(), t.rotation.copy()
        return super().ee_target()

    # ------------------------------------------------------------------ fault injection
    def inject_qp_failure(self, duration: float) -> None:
        """Make the QP report failure for the next ``duration`` [s] of simulated time."""
        if not (np.isfinite(duration) and duration >= 0):
            raise ValueError(f"duration must be finite and >= 0; got {duration}")
        self._inject_until = self._t + float(duration)

    # ------------------------------------------------------------------ QP mode
    def _new_controller(self, data: mujoco.MjData) -> LeggedManipulatorController:
        q, _ = self._bridge.to_pinocchio(data.qpos, data.qvel)
        cfg = b1z1_config(dt=self.physics_dt, **self.controller_config)
        return LeggedManipulatorController(self.robot, cfg, q, self._non_full_body)

    def _qp_step(self, data: mujoco.MjData) -> tuple[bool, str]:
        """One QP tick; return (ok, reason to switch)."""
        q, v = self._bridge.to_pinocchio(data.qpos, data.qvel)
        out = self.qp.compute(q, v)
        if self._t < self._inject_until:
            return False, "qp_failed"
        if out.status != "ok":
            return False, "qp_failed"
        self._relaxed_ticks = self._relaxed_ticks + 1 if out.relaxed >= RELAX_SWITCH else 0
        if self._relaxed_ticks >= RELAX_TICKS:
            return False, "qp_relaxed"
        self._qp_target = out.ee_target
        qj, vj = data.qpos[self._qadr[:18]], data.qvel[self._vadr[:18]]
        self._targets = qj + (out.tau[:18] + self._kd * vj) / self._kp
        rule = self._rule(data, self.qp.gait)
        if rule:
            return False, rule
        return True, ""

    def _tilt(self, data: mujoco.MjData) -> tuple[float, float]:
        """Return the trunk's roll/pitch rate [rad/s] and tilt from vertical [rad]."""
        _, ang = self.base_velocity(data)
        tilt = float(np.arccos(np.clip(data.xmat[self._base_body][8], -1.0, 1.0)))
        return float(np.hypot(ang[0], ang[1])), tilt

    def _rule(self, data: mujoco.MjData, gait) -> str:
        """Return the slip/stumble rule that fires now, or ''."""
        if self._t - self._mode_since < RULE_GRACE:
            self._slip = 0
            return ""
        rate, tilt = self._tilt(data)
        if rate > STUMBLE_RATE or tilt > STUMBLE_TILT:
            return "stumble"
        if not self.slip_rule:
            return ""
        slipping = False
        vel = self._vel6
        for leg, site in zip(c.LEGS, self._feet, strict=True):
            if gait.in_contact(leg) and gait.force_scale(leg) > 0.99:
                # world-frame (angular, linear) velocity of the foot-centre site
                mujoco.mj_objectVelocity(self._model, data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
                slipping |= bool(np.hypot(vel[3], vel[4]) > SLIP_SPEED)
        self._slip = self._slip + 1 if slipping else 0
        return "slip" if self._slip >= SLIP_STEPS else ""

    # ------------------------------------------------------------------ RL mode
    def _rl_step(self, data: mujoco.MjData) -> None:
        """Tick the policy every control period; keep its PD targets."""
        if self._tick_in == 0:
            self.clock.update(*self.command, self.control_dt)
            self.track_reference(data)
            action = self.policy.act(self.observe(data))
            self.apply(data, action)  # writes the PD targets into ctrl
            self._targets = data.ctrl[self._act18].copy()
        self._tick_in = (self._tick_in + 1) % self._k

    def _safe_to_return(self, data: mujoco.MjData) -> bool:
        t = self._t
        rate, tilt = self._tilt(data)
        if rate > 0.5 * STUMBLE_RATE or tilt > 0.5 * STUMBLE_TILT:
            self._calm_since = t
        gait = self.clock.scheduler
        return (
            t - self._mode_since >= MIN_RL_TIME
            and t - self._calm_since >= CALM_TIME
            and t >= self._inject_until
            and all(gait.in_contact(leg) for leg in gait.legs)
        )

    # ------------------------------------------------------------------ handovers
    def _to_rl(self, data: mujoco.MjData, reason: str) -> None:
        ctl = self.qp
        self._start_blend(self._targets.copy())  # the last good QP targets, held
        self.clock.take_over(ctl.gait_switch)
        self.tracker.take_over(ctl.base_ref)
        world = ctl.frame.ee_target()
        self._heading = self._heading_of(self._trunk(data))
        self.ee_rel = self._heading.actInv(world)
        self.q_arm = data.qpos[self._qadr[12:18]].copy()
        self.last_action = self.targets_to_action(self._targets[: self.policy.action_dim])
        self.mode = "rl"
        self._mode_since = self._calm_since = self._t
        self._tick_in = 0
        self.handover_log.append({"t": self._t, "to": "rl", "reason": reason, "max_dforce": 0.0})

    def _to_qp(self, data: mujoco.MjData) -> bool:
        ctl = self._new_controller(data)
        ctl.gait_switch.take_over(self.clock.switch)  # continue the policy's schedule
        heading = self._heading_of(self._trunk(data))
        ctl.take_over_ee_target(heading * self.ee_rel)
        ctl.set_command(v_x=self.command[0], yaw_rate=self.command[1])
        q, v = self._bridge.to_pinocchio(data.qpos, data.qvel)
        out = ctl.compute(q, v)
        if out.status != "ok" or out.relaxed:
            self._calm_since = self._t  # not yet: try again after another calm spell
            # The trial tick's schedule stays the policy's (its idle time does not): the
            # numbers of the design that shared one scheduler between the two, kept.
            trial = dataclasses.replace(ctl.gait_switch.state(), idle_time=self.clock.idle_time)
            self.clock.switch.restore(trial)
            return False
        self._start_blend(self._targets.copy())  # the policy's targets
        self.qp = ctl
        self.clock = type(self.clock)()
        qj, vj = data.qpos[self._qadr[:18]], data.qvel[self._vadr[:18]]
        self._targets = qj + (out.tau[:18] + self._kd * vj) / self._kp
        self._qp_target = out.ee_target
        self.mode = "qp"
        self._mode_since = self._t
        self._relaxed_ticks = 0
        self.handover_log.append({"t": self._t, "to": "qp", "reason": "safe", "max_dforce": 0.0})
        return True

    def _start_blend(self, old: np.ndarray) -> None:
        self._blend_from = old
        self._blend_start = self._t

    def _blend(self, data: mujoco.MjData) -> None:
        """Write the (blended) targets into ctrl."""
        target = self._targets
        if self._blend_from is not None:
            s = (self._t - self._blend_start) / max(self.blend_time, 1e-12)
            if s >= 1.0:
                self._blend_from = None
            else:
                target = (1.0 - s) * self._blend_from + s * target
        data.ctrl[self._act18] = target

    def _track_force(self, data: mujoco.MjData) -> None:
        """Record the largest per-step actuator force change since the last handover."""
        f = data.actuator_force[self._act18]
        if self.handover_log and self._t - self.handover_log[-1]["t"] <= FORCE_WINDOW:
            d = float(np.max(np.abs(f - self._last_force)))
            log = self.handover_log[-1]
            log["max_dforce"] = max(log["max_dforce"], d)
        self._last_force = f.copy()
