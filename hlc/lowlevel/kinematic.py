"""KinematicLowLevel: ideal whole-body tracking from wbc_qp's differential IK.

For fast, cheap high-level training. At ``ik_dt`` (10 Hz by default) a
:class:`wbc_qp.DifferentialIKQP` over the floating-base model solves for the
whole-body velocity with these tasks (base rows in the heading frame
``[fwd, lat, z, roll, pitch, yaw]``):

- the end-effector pose (``gripperStator``) at the accumulated target of the
  :class:`~hlc.lowlevel.command_frame.CommandFrame`, with its velocity fed forward;
- the base's planar pose following the integrated velocity command (feed-forward
  velocity plus feedback), roll level, height at nominal above the terrain and pitch 0
  with *low* weights, so the legs squat and the base pitches to extend the arm's reach
  (``non_full_body=True`` gives height and pitch a high weight: locked);
- a posture task toward the reset pose (stand legs, ``ARM_READY`` arm; low weight);
- feet: while standing (``|v_x|`` and ``|yaw_rate|`` <= 0.02) the four feet are stance
  contacts (``J_c v = 0``: they stay where they are); while walking they follow the
  base: position tasks to the stand footprint under the commanded base on the terrain
  surface (the feet glide, no stepping animation).

The IK state is integrated open loop (``pinocchio.integrate``) and sent to the kinematic
scene's ramp servos (:mod:`robots.b1z1.kinematic`): per IK interval the servo target
starts at the previous IK configuration and ramps at the IK velocity (plus the servo's
velocity lag ``kv / kp * v``), so ``mujoco.mj_step(model, data, n)`` runs the whole
interval with interpolated targets. The servos are force-limited: when one is held back
(the legs meet the table, the arm the object), the IK restarts from the measured
configuration and the command frame is kept near the base, so nothing winds up. The
gripper servo ramps at 3 rad/s toward open or closed under a 6 N m cap;
gripper-object contact is simulated.

Where no robot geom can touch anything and the object rests on its support
(:mod:`hlc.lowlevel.contact_free`, checked per servo interval with MuJoCo's collision
detection at inflated margins), the physics is skipped: the joints are set to the
ramp's end, which is what the ideal servos reach. The gripper's servo is not ideal: while
it moves the physics runs, or, with ``lone_gripper`` (off by default), its joint is
simulated on its own (:class:`~hlc.lowlevel.lone_joint.LoneJoint`).

Cost per 0.1 s step (CPU, this machine): ~0.4 ms at the default 10 Hz IK with the
physics skipped, ~1 ms with it (5 ms physics step; more with contacts: the solver then
iterates); ``python -m hlc.lowlevel.benchmark`` measures it and the tracking errors for
other settings (``physics_dt=0.01`` halves the physics, see :class:`KinematicConfig`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin

from hlc.lowlevel.base import LowLevel, LowLevelCommand, LowLevelStatus
from hlc.lowlevel.command_frame import CommandFrame, rx, ry, rz, ypr
from hlc.lowlevel.contact_free import ContactFreeCheck
from hlc.lowlevel.kinematic_config import KinematicConfig
from hlc.lowlevel.kinematic_ik import KinematicIK
from hlc.lowlevel.lone_joint import LoneJoint
from hlc.lowlevel.registry import register
from robots.b1z1 import constants as c
from robots.b1z1.kinematic import (
    GRIPPER_SPEED,
    SERVO_JOINTS,
    build_kinematic_scene,
)
from robots.b1z1.model import Scene

#: Gripper joint speed in [rad/s] below which it counts as settled (physics may be
#: skipped and the joint is held): its servo then creeps the last ~0.015 rad to the target
#: with a ~0.3 s time constant (joint friction loss 1 N m against kp 20 N m/rad).
GRIPPER_REST_SPEED = 0.05


class _LastPointHeight:
    """A terrain height function that remembers its last scalar ``(x, y)`` answer."""

    def __init__(self, height_at) -> None:
        self.height_at = height_at
        self._key: tuple[float, float] | None = None
        self._z = 0.0

    def __call__(self, x, y):
        """Return ``height_at(x, y)``; a repeated scalar point is not queried again."""
        # isinstance first: floats (numpy's too) are scalars, np.ndim costs ~1 us each
        if not (isinstance(x, float) and isinstance(y, float)) and (np.ndim(x) or np.ndim(y)):
            return self.height_at(x, y)
        key = (float(x), float(y))
        if key != self._key:
            self._z = self.height_at(x, y)
            self._key = key
        return self._z


@register
class KinematicLowLevel(LowLevel):
    """Ideal whole-body tracking (diff-IK posture, servo-driven kinematic scene).

    Args:
        config: settings; keyword arguments override its fields.
    """

    name = "kinematic"

    def __init__(self, config: KinematicConfig | None = None, **overrides) -> None:
        cfg = replace(config or KinematicConfig(), **overrides)
        self.cfg = cfg
        self.physics_dt = cfg.physics_dt
        self._k = round(cfg.ik_dt / cfg.physics_dt)
        self.ik = KinematicIK(cfg)
        pin_model = self.ik.robot.model
        self.q_stand = self.ik.q_stand
        self._grip_q = pin_model.joints[pin_model.getJointId(c.GRIPPER_JOINT)].idx_q
        self._footprint = self.ik.footprint
        self.frame = CommandFrame(self.ik.shoulder)
        self._arm_q = [pin_model.joints[pin_model.getJointId(j)].idx_q for j in c.ARM_JOINTS]
        self._limb_q = np.array(
            [pin_model.joints[pin_model.getJointId(j)].idx_q for j in SERVO_JOINTS[6:]]
        )
        self.q = self.q_stand.copy()
        self.non_full_body = False
        self._servo_q = np.zeros(len(SERVO_JOINTS))
        tol_m, tol_rad = cfg.resync_tolerance
        self._resync_tol = np.r_[np.full(3, tol_m), np.full(len(SERVO_JOINTS) - 3, tol_rad)]
        self._height_at = None
        self._ground_key = None
        self._feet_z = np.zeros(len(c.FOOT_FRAMES))
        self._ahead: dict[tuple[float, float, float], np.ndarray] = {}

    # ------------------------------------------------------------------ scene
    def build_scene(
        self, terrain: str, table_height: float, object_category: str | None, seed: int
    ) -> Scene:
        """Return the kinematic scene (:func:`robots.b1z1.kinematic.build_kinematic_scene`)."""
        return build_kinematic_scene(
            terrain,
            table_height,
            object_category,
            seed,
            timestep=self.physics_dt,
            servo_bandwidth=self.cfg.servo_frequency * self.physics_dt,
        )

    def bind(self, scene: Scene) -> None:
        """Bind to ``scene``'s model (a kinematic scene with this ``physics_dt``)."""
        m = scene.model
        if not scene.extras.get("kinematic"):
            raise ValueError("KinematicLowLevel needs a scene from its build_scene")
        self._check_timestep(m)
        # ~0.1 ms: redone on every bind (pooled scenes are copied per episode, so a
        # cache keyed by model would grow without bound)
        acts = [m.actuator(j) for j in SERVO_JOINTS]
        self._model = m
        self._act_ids = np.array([a.id for a in acts])
        self._actadr = np.array([int(m.actuator_actadr[i]) for i in self._act_ids])
        self._lag = -m.actuator_biasprm[self._act_ids, 2] / m.actuator_gainprm[self._act_ids, 0]
        self._qadr_s = np.array([int(m.joint(j).qposadr[0]) for j in SERVO_JOINTS])
        self._vadr_s = np.array([int(m.joint(j).dofadr[0]) for j in SERVO_JOINTS])
        self._grip_act = m.actuator(c.GRIPPER_JOINT).id
        self._grip_vadr = int(m.joint(c.GRIPPER_JOINT).dofadr[0])
        self._grip_actadr = int(m.actuator_actadr[self._grip_act])
        self._bind_readouts(scene)
        lo, hi = m.actuator_actrange[self._grip_act]
        self._grip_range = (float(lo), float(hi))
        self._free_check = (
            ContactFreeCheck(m, self._base_body, self.cfg.free_margin)
            if self.cfg.skip_free_physics
            else None
        )
        self._lone_gripper = (  # a moving gripper's path where the physics is skipped
            LoneJoint(m, c.GRIPPER_JOINT, c.GRIPPER_JOINT)
            if self._free_check is not None and self.cfg.lone_gripper
            else None
        )
        # fallen() runs at the end of step() and again in the caller, at the same base
        # position: remember the last point query (one terrain query instead of two)
        self._height_at = _LastPointHeight(scene.info.terrain.height_at)
        self._ground_key: tuple[float, float, float] | None = None

    # ------------------------------------------------------------------ helpers
    def _servo_targets(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the servo joint targets (25,) of Pinocchio configuration ``q`` into ``out``."""
        rot = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        yaw, pitch, roll = ypr(rot)
        prev_yaw = out[3]
        yaw = prev_yaw + (yaw - prev_yaw + np.pi) % (2 * np.pi) - np.pi  # unwrap
        out[:3] = q[:3]
        out[3:6] = yaw, pitch, roll
        out[6:] = q[self._limb_q]
        return out

    def _ground(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.asarray(self._height_at(x, y), dtype=float)

    def set_mode(self, non_full_body: bool) -> None:
        """Lock (True) or free base height and pitch."""
        self.non_full_body = bool(non_full_body)
        self.ik.set_mode(self.non_full_body)

    # ------------------------------------------------------------------ contract
    def reset(
        self,
        data: mujoco.MjData,
        base_xy_yaw: tuple[float, float, float],
        non_full_body: bool = False,
    ) -> None:
        """Stand the robot at ``(x, y, yaw)`` on the terrain, gripper open, EE target here."""
        x, y, yaw = self._planar_pose(base_xy_yaw)
        self.set_mode(non_full_body)
        ground = float(self._ground(x, y))
        q = self.q_stand.copy()
        q[:3] = x, y, ground + self.cfg.base_height
        quat = pin.Quaternion(rz(yaw))
        q[3:7] = quat.x, quat.y, quat.z, quat.w
        q[self._grip_q] = c.GRIPPER_OPEN
        for idx, val in zip(self._arm_q, self.cfg.arm_ready, strict=True):
            q[idx] = val
        self.q = q
        ik = self.ik
        ik.reset(q)
        self.frame.reset(x, y, yaw, ground, ik.robot.frame_placement(ik.ee.frame_id))
        ik.ee.set_target(self.frame.ee_target())
        self._servo_q[3] = yaw
        self._servo_targets(q, self._servo_q)
        m = self._model
        data.qpos[self._qadr_s] = self._servo_q
        data.qvel[self._vadr_s] = 0.0
        data.qpos[self._gripper_qadr] = c.GRIPPER_OPEN
        data.qvel[self._grip_vadr] = 0.0
        data.act[self._actadr] = self._servo_q
        data.act[self._grip_actadr] = c.GRIPPER_OPEN
        data.ctrl[:] = 0.0
        data.ctrl[self._grip_act] = -GRIPPER_SPEED
        self._ground_key = None
        self._ik_failures = 0
        mujoco.mj_forward(m, data)

    def _resync(self, data: mujoco.MjData, expected: np.ndarray) -> bool:
        """Restart the IK from the measured joints where the servos were held back.

        When a servo lags its target by more than ``resync_tolerance`` (the table stops
        the base, the object blocks the arm), the IK state and the servo ramps restart
        from the measured configuration and the command frame (the base target) is
        pulled to within ``frame_lead`` of the measured base, so targets do not wind up
        behind an obstacle. Returns whether it resynced.
        """
        measured = data.qpos[self._qadr_s]
        dev = measured - expected
        # |dev| <= (tol_m for the base position, tol_rad for the joints), NaN failing it
        if (np.abs(dev, out=dev) <= self._resync_tol).all():
            return False
        # the command frame (the base target) stays within frame_lead of the base
        frame = self.frame
        lead = frame.xy - measured[:2]
        dist = math.sqrt(lead.dot(lead))  # np.linalg.norm's own formula, without its overhead
        max_m, max_rad = self.cfg.frame_lead
        if dist > max_m:
            frame.xy = measured[:2] + lead * (max_m / dist)
        dyaw = (frame.yaw - measured[3] + np.pi) % (2 * np.pi) - np.pi
        if abs(dyaw) > max_rad:
            frame.yaw = float(measured[3] + np.clip(dyaw, -max_rad, max_rad))
        yaw, pitch, roll = measured[3:6]
        rot = rz(yaw) @ ry(pitch) @ rx(roll)
        quat = pin.Quaternion(rot)
        q = self.q.copy()
        q[:3] = measured[:3]
        q[3:7] = quat.x, quat.y, quat.z, quat.w
        q[self._limb_q] = measured[6:]
        self.q = q
        expected[:] = measured
        return True

    def _query_ahead(self, command: LowLevelCommand, n: int) -> None:
        """Query the terrain under the feet of every IK update of this step at once.

        Walking, the command frame moves on by exact arcs between the updates; each
        update's feet are where :meth:`_ik_update` puts them from the frame it will
        find (the same arithmetic), so one vectorized terrain query (~60 us) serves all
        of them. A resync that moves the frame misses this table and queries anew.
        """
        self._ahead: dict[tuple[float, float, float], np.ndarray] = {}
        if not command.moving or n <= self._k:
            return
        frame = copy.copy(self.frame)  # integrate() rebinds xy: the copy is independent
        keys, points = [], []
        done = 0
        while done < n:
            k = min(self._k, n - done)
            rel = self._footprint @ frame.heading()[:2, :2].T
            keys.append((frame.xy[0], frame.xy[1], frame.yaw))
            points.append(frame.xy + rel)
            frame.integrate(command.v_x, command.yaw_rate, k * self.physics_dt)
            done += k
        xy = np.concatenate(points)
        z = self._ground(xy[:, 0], xy[:, 1])
        nf = len(self._footprint)
        self._ahead = {key: z[i * nf : (i + 1) * nf] for i, key in enumerate(keys)}

    def _ik_update(self, command: LowLevelCommand, dt: float) -> bool:
        """Advance the IK state by ``dt`` [s]; return whether the QP solved.

        The IK (:meth:`KinematicIK.solve`) tracks the command frame's targets at the
        interval's start with their velocity fed forward; the frame moves on after.
        """
        frame = self.frame
        rel = self._footprint @ frame.heading()[:2, :2].T
        key = (frame.xy[0], frame.xy[1], frame.yaw)
        if key != self._ground_key:  # the frame moved: query the terrain (~0.1 ms)
            z = self._ahead.get(key)
            if z is None:
                feet_xy = frame.xy + rel
                z = self._ground(feet_xy[:, 0], feet_xy[:, 1])
            self._feet_z = z
            self._ground_key = key
        v = self.ik.solve(
            self.q, frame, command.v_x, command.yaw_rate, rel, self._feet_z, command.moving
        )
        frame.integrate(command.v_x, command.yaw_rate, dt)
        if v is None:
            return False
        self.q = pin.integrate(self.ik.robot.model, self.q, v * dt)
        return True

    def _skip_physics(self, data: mujoco.MjData, nxt: np.ndarray, vel: np.ndarray, k: int) -> bool:
        """Run one servo interval of ``k`` steps without physics if nothing can touch.

        (See ContactFreeCheck.) Then the servo joints are set to the ramp's end ``nxt`` at
        velocity ``vel`` (what the stiff servos reach with no contact), the activations as
        the physics would leave them, and the time advances. The gripper's servo is not
        ideal (torque-capped, damped, with joint friction): settled (its target at the
        end the command drives it to, the joint still) it is held; moving, the physics
        runs, or with ``lone_gripper`` its joint is simulated on its own
        (:class:`~hlc.lowlevel.lone_joint.LoneJoint`) and the contact check covers where
        that takes the jaw. Returns False (``data`` unchanged) when the physics must
        run: the caller steps.
        """
        check = self._free_check
        if check is None:
            return False
        qpos, qvel, act = data.qpos, data.qvel, data.act
        g, gv, ga = self._gripper_qadr, self._grip_vadr, self._grip_actadr
        ctrl = float(data.ctrl[self._grip_act])
        lo, hi = self._grip_range
        moving = abs(qvel[gv]) > GRIPPER_REST_SPEED or float(act[ga]) != (hi if ctrl > 0 else lo)
        if (moving and self._lone_gripper is None) or not check.at_rest(data):
            return False
        grip = None  # the gripper's (q, v, act) at the interval's end; None: held
        if moving:
            grip = self._lone_gripper.step(float(qpos[g]), float(qvel[gv]), float(act[ga]), ctrl, k)
        m = self._model
        p0 = data.geom_xpos[check.robot]  # a copy (fancy indexing)
        start, g0 = qpos[self._qadr_s].copy(), float(qpos[g])
        qpos[self._qadr_s] = nxt
        if grip is not None:
            qpos[g] = grip[0]
        mujoco.mj_kinematics(m, data)
        margins = check.margins(p0, data.geom_xpos[check.robot])
        touching = check.touching(data, margins)
        qpos[self._qadr_s], qpos[g] = start, g0
        if touching:
            return False
        mujoco.mj_kinematics(m, data)
        if check.touching(data, margins):
            return False
        qpos[self._qadr_s] = nxt
        if grip is not None:
            qpos[g], qvel[gv], act[ga] = grip
        else:
            qvel[gv] = 0.0
        mujoco.mj_kinematics(m, data)  # the next interval's check starts from here
        qvel[self._vadr_s] = vel
        data.ctrl[self._act_ids] = vel
        act[self._actadr] = nxt + self._lag * vel
        data.time += k * self.physics_dt
        return True

    def step(
        self, data: mujoco.MjData, command: LowLevelCommand, duration: float
    ) -> LowLevelStatus:
        """Track ``command`` for ``duration`` [s]: IK every ``ik_dt``, servos in between."""
        n = self._begin_step(command, duration, True)
        m = self._model
        reach = self.cfg.reach_locked if self.non_full_body else self.cfg.reach
        self.frame.apply_delta(command.ee_delta, reach)
        data.ctrl[self._grip_act] = GRIPPER_SPEED if command.close_gripper else -GRIPPER_SPEED
        failures = 0
        done = 0
        start = self._servo_q
        nxt = start.copy()
        resyncs = 0
        skipped = 0
        self._query_ahead(command, n)
        while done < n:
            k = min(self._k, n - done)
            dt = k * self.physics_dt
            if self._resync(data, start):
                resyncs += 1
            if not self._ik_update(command, dt):
                failures += 1
            self._servo_targets(self.q, nxt)
            vel = (nxt - start) / dt
            if self._skip_physics(data, nxt, vel, k):
                skipped += k
            else:
                data.ctrl[self._act_ids] = vel
                data.act[self._actadr] = start + self._lag * vel
                mujoco.mj_step(m, data, k)
            start[:] = nxt
            done += k
        # the ramp ends at the last target (drop the lag offset, hold still)
        data.act[self._actadr] = start
        data.ctrl[self._act_ids] = 0.0
        mujoco.mj_forward(m, data)
        self._ik_failures += failures
        info = {
            "ik_failures": failures,
            "resyncs": resyncs,
            "walking": self.ik.walking,
            "physics_skipped": skipped,
        }
        return self._end_step(data, info, "ik_failed" if failures else "")

    def ee_target(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the accumulated EE target (world): position (3,) [m], rotation (3, 3)."""
        t = self.frame.ee_target()
        return t.translation.copy(), t.rotation.copy()
