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
from hlc.lowlevel.lone_joint import LoneJoint
from hlc.lowlevel.registry import register
from robots.b1z1 import constants as c
from robots.b1z1.kinematic import (
    GRIPPER_SPEED,
    SERVO_JOINTS,
    build_kinematic_scene,
)
from robots.b1z1.model import Scene, load_pinocchio, stand_configuration
from wbc_qp import (
    BaseTask,
    DifferentialIKQP,
    FramePositionTask,
    FrameTask,
    PointContact,
    PostureTask,
    ProxQPSolver,
    QPProblem,
    RobotModel,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Gripper joint speed in [rad/s] below which it counts as settled (physics may be
#: skipped and the joint is held): its servo then creeps the last ~0.015 rad to the target
#: with a ~0.3 s time constant (joint friction loss 1 N m against kp 20 N m/rad).
GRIPPER_REST_SPEED = 0.05


class _KinematicsModel(RobotModel):
    """RobotModel whose update computes kinematics and Jacobians only (no dynamics)."""

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute frame placements and Jacobians at ``q`` (``v`` is stored)."""
        self.q, self.v = q, v
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)  # also the forward kinematics (oMi)
        pin.updateFramePlacements(m, d)
        self.tick += 1
        self._jac.clear()
        self._drift.clear()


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
        gain = cfg.ik_correction / cfg.ik_dt
        pin_model = load_pinocchio()
        robot = _KinematicsModel(pin_model, actuated_joints=c.ACTUATED_JOINTS)
        self.robot = robot
        self.q_stand = stand_configuration(pin_model)
        robot.update(self.q_stand, np.zeros(robot.nv))
        self.ee = FrameTask(
            robot, c.GRIPPER_STATOR_FRAME, cfg.ee_weight[:3], cfg.ee_weight[3:], ik_gain=gain
        )
        self.base = BaseTask(robot, c.BASE_FRAME, cfg.base_weight, ik_gain=gain)
        self.feet = [FramePositionTask(robot, f, 0.0, ik_gain=gain) for f in c.FOOT_FRAMES]
        w = np.full(robot.nv - 6, cfg.posture_weight)
        self._grip_v = pin_model.joints[pin_model.getJointId(c.GRIPPER_JOINT)].idx_v
        self._grip_q = pin_model.joints[pin_model.getJointId(c.GRIPPER_JOINT)].idx_q
        w[self._grip_v - 6] = 100.0
        self.posture = PostureTask(robot, w, ik_gain=cfg.posture_gain)
        self.posture.set_target(self.q_stand)
        contacts = []
        for f in c.FOOT_FRAMES:
            contact = PointContact(robot, f)
            contacts.append(contact)
        self._tasks_stand = [self.ee, self.base, self.posture]
        self._tasks_walk = [*self._tasks_stand, *self.feet]
        self.ik = DifferentialIKQP(robot, list(self._tasks_stand), contacts, dt=cfg.ik_dt)
        # what _ik_problem needs of the generic build: contact names, limits
        if [ct.frame_id for ct in contacts] != [f.frame_id for f in self.feet]:
            raise AssertionError("the stance contacts must be the feet tasks' frames")
        self._contact_names = tuple(self.ik.contacts)
        self._vmax = robot.v_max.copy()
        self._vmax[: robot.n_base] = np.inf
        limited = np.isfinite(robot.q_lower) & np.isfinite(robot.q_upper)
        scalar = np.zeros(robot.nv, bool)
        scalar[robot._scalar_v] = True
        self._limit_v = np.flatnonzero(limited & scalar)
        q_of_v = np.zeros(robot.nv, int)
        q_of_v[robot._scalar_v] = robot._scalar_q
        self._limit_q = q_of_v[self._limit_v]
        self._limit_lo = robot.q_lower[self._limit_v]
        self._limit_hi = robot.q_upper[self._limit_v]
        self._limit_vlo = -self._vmax[self._limit_v]
        self._limit_vhi = self._vmax[self._limit_v]
        self._row_bufs: dict[tuple[bool, ...], tuple[np.ndarray, ...]] = {}
        self._no_ineq = (np.zeros((0, robot.nv)), np.zeros(0))
        self._kkt: dict[int, np.ndarray] = {}
        self.solver = ProxQPSolver()
        # Stand footprint: feet relative to the base, heading frame (x, y).
        base0 = robot.frame_placement(robot.frame_id(c.BASE_FRAME)).translation
        self._footprint = np.array(
            [
                robot.frame_placement(robot.frame_id(f)).translation[:2] - base0[:2]
                for f in c.FOOT_FRAMES
            ]
        )
        shoulder = robot.frame_placement(robot.frame_id("link01")).translation.copy()
        shoulder[2] -= base0[2] - cfg.base_height
        self.frame = CommandFrame(shoulder - np.r_[base0[:2], 0.0])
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
        self._v0 = np.zeros(robot.nv)
        self._v_world = np.zeros(6)
        self._eye3 = np.eye(3)
        self._no_contacts: tuple[str, ...] = ()
        self._walking = False
        self._held = (np.zeros(0, bool), np.zeros(0, bool))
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
        w = np.array(self.cfg.base_weight, dtype=float)
        if self.non_full_body:
            w[2] = w[4] = self.cfg.locked_weight
        self.base.set_weight(w)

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
        self.posture.set_target(q)
        robot = self.robot
        robot.update(q, np.zeros(robot.nv))
        self.frame.reset(x, y, yaw, ground, robot.frame_placement(self.ee.frame_id))
        self.ee.set_target(self.frame.ee_target())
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
        self._walking = False
        for task in self.feet:
            task.set_weight(0.0)
        self.ik.tasks = self._tasks_stand
        self._ground_key = None
        self._ik_failures = 0
        self._held = (np.zeros(0, bool), np.zeros(0, bool))  # the bounded solve's active set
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

    def _ik_problem(self, heading_t: np.ndarray) -> QPProblem:
        """Return ``self.ik.build(...)`` of the current tasks, in fewer numpy calls.

        The same rows, order and arithmetic as :meth:`wbc_qp.DifferentialIKQP.build` over
        this backend's tasks (EE pose, base, posture, walking feet; the stance contacts
        while standing), so the same numbers (``tests/hlc/test_lowlevel.py`` compares
        them), for about half the cost. ``heading_t`` is the transposed heading rotation
        of the base (:class:`wbc_qp.BaseTask`'s frame) at the robot's state.
        """
        robot, ik = self.robot, self.ik
        m, d, q = robot.model, robot.data, robot.q
        walking = ik.tasks is self._tasks_walk
        ee, base, posture = self.ee, self.base, self.posture
        feet = self.feet if walking else ()
        on = (ee.enabled, base.enabled, posture.enabled, *(f.enabled for f in feet))
        J, ref, w, WJ = self._rows(on)  # the stacked rows, written in place
        r = 0
        if on[0]:
            cur = d.oMf[ee.frame_id]
            e = ref[r : r + 6]
            e[:3] = ee.target.translation - cur.translation
            e[3:] = pin.log3(ee.target.rotation @ cur.rotation.T)
            J[r : r + 6] = pin.getFrameJacobian(m, d, ee.frame_id, _LWA)
            e *= ee.ik_gain  # target_velocity + ik_gain * e, in place
            e += ee.target_velocity
            w[r : r + 6] = ee.weight
            r += 6
        if on[1]:
            h = heading_t
            cur = d.oMf[base.frame_id]
            e = np.empty(6)
            e[:3] = base.target.translation - cur.translation
            e[3:] = pin.log3(base.target.rotation @ cur.rotation.T)
            Jb = pin.getFrameJacobian(m, d, base.frame_id, _LWA)
            np.matmul(h, Jb[:3], out=J[r : r + 3])
            np.matmul(h, Jb[3:], out=J[r + 3 : r + 6])
            er = ref[r : r + 6]
            np.matmul(h, e[:3], out=er[:3])
            np.matmul(h, e[3:], out=er[3:])
            er *= base.ik_gain
            er += base.target_velocity
            w[r : r + 6] = base.weight
            r += 6
        if on[2]:  # its rows of J are the constant posture._J, written by _rows
            nj = posture.dim
            diff = pin.difference(m, q, posture.target)[robot.n_base :]
            e = ref[r : r + nj]
            np.multiply(diff, posture.ik_gain, out=e)
            e += posture.target_velocity
            w[r : r + nj] = posture.weight
            r += nj
        foot_jac = [pin.getFrameJacobian(m, d, f.frame_id, _LWA)[:3] for f in self.feet]
        for i, (task, enabled) in enumerate(zip(feet, on[3:], strict=True)):
            if enabled:
                e = ref[r : r + 3]
                np.subtract(task.target.translation, d.oMf[task.frame_id].translation, out=e)
                J[r : r + 3] = foot_jac[i]
                e *= task.ik_gain
                e += task.target_velocity
                w[r : r + 3] = task.weight
                r += 3
        nv = robot.nv
        if r:
            np.multiply(w[:, None], J, out=WJ)
            H = J.T @ WJ
            g = -WJ.T @ ref
        else:
            H, g = np.zeros((nv, nv)), np.zeros(nv)
        H.ravel()[:: nv + 1] += ik.damping  # the diagonal (a view: H is contiguous)
        names = self._no_contacts if walking else self._contact_names
        A = np.zeros((0, nv)) if walking else np.concatenate(foot_jac)
        # joint position bounds over one step (DifferentialIKQP's), velocity limits
        qj = q[self._limit_q]
        lo = np.minimum(ik.limit_gain * (self._limit_lo - qj) / ik.dt, 0.0)
        hi = np.maximum(ik.limit_gain * (self._limit_hi - qj) / ik.dt, 0.0)
        lb, ub = -self._vmax, self._vmax.copy()
        lb[self._limit_v] = np.maximum(lo, self._limit_vlo)
        ub[self._limit_v] = np.minimum(hi, self._limit_vhi)
        no_c, no_b = self._no_ineq
        b = np.zeros(3 * len(names))
        return QPProblem(H, g, A, b, no_c, no_b, no_b, lb, ub, key=("ik",) + names)

    def _rows(self, on: tuple[bool, ...]) -> tuple[np.ndarray, ...]:
        """Return buffers ``(J, ref, w, WJ)`` of :meth:`_ik_problem`'s stacked task rows.

        ``on`` says which of the tasks (EE, base, posture, walking feet) are enabled; one
        set of buffers per combination, the posture's constant Jacobian rows filled in.
        """
        bufs = self._row_bufs.get(on)
        if bufs is None:
            dims = (6, 6, self.posture.dim, *(3 for _ in on[3:]))
            n = sum(dim for dim, enabled in zip(dims, on, strict=True) if enabled)
            nv = self.robot.nv
            J = np.zeros((n, nv))
            if on[2]:
                r = 6 * on[0] + 6 * on[1]
                J[r : r + self.posture.dim] = self.posture._J
            bufs = self._row_bufs[on] = (J, np.zeros(n), np.zeros(n), np.zeros((n, nv)))
        return bufs

    def _solve(self, problem: QPProblem) -> np.ndarray | None:
        """Solve the IK QP: the equality-constrained optimum if it is inside the bounds.

        That optimum is one linear solve of the KKT system (~50 us against ~100 us
        for a warm-started ProxQP); when it violates a joint position or velocity
        bound (a third of the updates in training, mostly one to three arm joints), a
        few active-set iterations (:meth:`_solve_bounded`) find the bounded optimum,
        and ProxQP solves the problem only where they do not converge. Returns None when
        ProxQP fails.
        """
        n, m = problem.n, problem.A.shape[0]
        if problem.C.shape[0] == 0:
            K = self._kkt.get(m)
            if K is None:
                K = self._kkt[m] = np.zeros((n + m, n + m))
            K[:n, :n] = problem.H
            K[:n, n:] = problem.A.T
            K[n:, :n] = problem.A
            rhs = np.concatenate((-problem.g, problem.b))
            try:
                x = np.linalg.solve(K, rhs)[:n]
            except np.linalg.LinAlgError:
                x = None
            if x is not None:
                low, high = x < problem.lb, x > problem.ub
                if not (low.any() or high.any()):
                    return x
                x = self._solve_bounded(problem, low, high)
                if x is not None:
                    return x
        sol = self.solver.solve(problem)
        return sol.x if sol.ok else None

    def _solve_bounded(
        self, problem: QPProblem, low: np.ndarray, high: np.ndarray, max_iter: int = 30
    ) -> np.ndarray | None:
        """Return the optimum of the box- and equality-constrained QP, or None.

        Primal-dual active set: variables in ``low`` / ``high`` (the bounds the
        unconstrained optimum violates, first together with those held at the last
        bounded solve, then, if that does not converge, alone) and those with equal
        bounds are held at their bound and the KKT system is solved with their rows
        replaced by ``x_i = bound``; free variables past a bound join the set, held ones
        whose multiplier has the wrong sign leave it (the worst one), until the KKT
        conditions hold (then the answer is the QP's unique optimum: ``H`` is positive
        definite) or ``max_iter`` solves are spent (None: the caller uses ProxQP).
        """
        H, g, A, b, lb, ub = problem.H, problem.g, problem.A, problem.b, problem.lb, problem.ub
        n, m = problem.n, A.shape[0]
        K0 = np.zeros((n + m, n + m))
        K0[:n, :n] = H
        K0[:n, n:] = A.T
        K0[n:, :n] = A
        rhs0 = np.concatenate((-g, b))
        pinned = lb == ub
        tol = 1e-9 * (1.0 + np.abs(g).max())
        starts = [(low, high)]
        prev_low, prev_high = self._held
        if prev_low.shape == (n,) and ((prev_low & ~low) | (prev_high & ~high)).any():
            starts.insert(0, (low | (prev_low & ~high), high | (prev_high & ~low)))
        for low, high in starts:
            high = high & ~pinned & np.isfinite(ub)
            low = (low | pinned) & ~high & np.isfinite(lb)
            for _ in range(max_iter):
                held = np.flatnonzero(low | high)
                K, rhs = K0.copy(), rhs0.copy()
                K[held] = 0.0
                K[held, held] = 1.0
                rhs[held] = np.where(low[held], lb[held], ub[held])
                try:
                    sol = np.linalg.solve(K, rhs)
                except np.linalg.LinAlgError:
                    break
                x = sol[:n]
                if not np.isfinite(sol).all():
                    break
                below, above = x < lb - tol, x > ub + tol
                if below.any() or above.any():
                    low, high = low | below, high | above
                    continue
                # multipliers of the held bounds: >= 0 at a lower, <= 0 at an upper bound
                r = K0[held] @ sol + g[held]
                wrong = np.where(pinned[held], -np.inf, np.where(low[held], -r, r))
                worst = int(np.argmax(wrong)) if held.size else 0
                if held.size and wrong[worst] > tol:
                    low[held[worst]] = high[held[worst]] = False
                    continue
                self._held = (low & ~pinned, high)
                return np.clip(x, lb, ub)
        return None

    def _bound_base(self, problem: QPProblem, ground: float, dt: float) -> None:
        """Bound the base's height above ``ground`` and its pitch (the qp backend's limits).

        Hard bounds on the base's local z and pitch-rate velocities over one IK period
        (small-tilt approximation): the EE task may squat and pitch the body only down to
        ``height_bounds[0]`` and up to ``pitch_limit``; beyond, the arm must do the rest.
        """
        lo, hi = self.cfg.height_bounds
        z = self.q[2] - ground
        # pitch of Rz Ry Rx: asin(-R[2, 0]), R[2, 0] of the (x, y, z, w) quaternion as
        # Eigen's toRotationMatrix forms it (in floats: ~25 us cheaper per update)
        qx, qy, qz, qw = self.q[3:7].tolist()
        r20 = qx * (2.0 * qz) - qw * (2.0 * qy)
        pitch = float(np.arcsin(min(max(-r20, -1.0), 1.0)))  # numpy's asin, as ypr
        p = self.cfg.pitch_limit
        for i, low, high in (
            (2, (lo - z) / dt, (hi - z) / dt),
            (4, (-p - pitch) / dt, (p - pitch) / dt),
        ):
            a, b = max(problem.lb[i], low), min(problem.ub[i], high)
            if a > b:  # outside the band: head straight back into it
                a = b = low if z < lo or pitch < -p else high
            problem.lb[i], problem.ub[i] = a, b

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
        """Advance the IK state by ``dt`` [s]; return whether the QP solved."""
        # Targets at the interval's start with their velocity fed forward: the IK state
        # then tracks a moving target without lag or lead; the frame moves on after.
        cfg, robot, frame = self.cfg, self.robot, self.frame
        walking = command.moving
        robot.update(self.q, self._v0)
        v_x, w = command.v_x, command.yaw_rate
        heading = frame.heading()  # rz(frame.yaw)
        cy, sy = heading[0, 0], heading[1, 0]  # its cos and sin of the yaw
        v_world = self._v_world
        v_world[0], v_world[1], v_world[5] = v_x * cy, v_x * sy, w
        # base: planar pose of the command frame, height over the terrain under the feet
        rel = self._footprint @ heading[:2, :2].T
        feet_xy = frame.xy + rel
        key = (frame.xy[0], frame.xy[1], frame.yaw)
        if key != self._ground_key:  # the frame moved: query the terrain (~0.1 ms)
            z = self._ahead.get(key)
            self._feet_z = self._ground(feet_xy[:, 0], feet_xy[:, 1]) if z is None else z
            self._ground_key = key
        feet_z = self._feet_z
        ground = float(feet_z.sum()) / feet_z.size  # np.mean of the 4 feet, cheaper
        base_pos = np.array([frame.xy[0], frame.xy[1], ground + cfg.base_height])
        self.base.target = pin.SE3(heading, base_pos)
        self.base.target_velocity_world = v_world
        # BaseTask refreshes its heading-frame target velocity inside compute_error,
        # which Task.velocity_reference calls *after* reading target_velocity: refresh
        # it here (as compute_error does: world axes turned by the base's yaw), or the
        # IK feeds the previous update's velocity forward
        rot = robot.frame_placement(self.base.frame_id).rotation
        h = rz(float(np.arctan2(rot[1, 0], rot[0, 0]))).T
        tv_base = np.empty(6)
        tv_base[:3], tv_base[3:] = h @ v_world[:3], h @ v_world[3:]
        self.base.target_velocity = tv_base
        # end effector: target and its velocity under the command
        ee = frame.ee_target()
        self.ee.target = ee
        r = ee.translation
        tv = self.ee.target_velocity
        tv[0] = v_world[0] - w * (r[1] - frame.xy[1])
        tv[1] = v_world[1] + w * (r[0] - frame.xy[0])
        tv[2:5] = 0.0
        tv[5] = w
        # feet: contacts while standing, glide with the base while walking
        if walking != self._walking:
            weight = cfg.foot_weight if walking else 0.0
            for task in self.feet:
                task.set_weight(weight)
            self.ik.tasks = self._tasks_walk if walking else self._tasks_stand
            self._walking = walking
        if walking:
            for i, task in enumerate(self.feet):
                task.target = pin.SE3(
                    self._eye3, np.array([feet_xy[i, 0], feet_xy[i, 1], feet_z[i] + c.FOOT_RADIUS])
                )
                fv = task.target_velocity
                fv[0] = v_world[0] - w * rel[i, 1]
                fv[1] = v_world[1] + w * rel[i, 0]
                fv[2] = 0.0
        problem = self._ik_problem(h)
        self._bound_base(problem, ground, dt)
        v = self._solve(problem)
        frame.integrate(v_x, w, dt)
        if v is None:
            return False
        v[self._grip_v] = 0.0
        self.q = pin.integrate(robot.model, self.q, v * dt)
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
            "walking": self._walking,
            "physics_skipped": skipped,
        }
        return self._end_step(data, info, "ik_failed" if failures else "")

    def ee_target(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the accumulated EE target (world): position (3,) [m], rotation (3, 3)."""
        t = self.frame.ee_target()
        return t.translation.copy(), t.rotation.copy()
