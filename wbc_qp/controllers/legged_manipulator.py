"""LeggedManipulatorController: walk a legged robot while tracking an end-effector pose.

Composed from the library's parts: a gait scheduler (stand/trot), a Raibert foothold
planner, swing trajectories, a base reference integrated from the velocity command, and
one inverse-dynamics QP over ``[a, f]`` per tick whose tasks are the base, the swing
feet, the end effector and a posture, with the stance feet as contacts.

Command semantics (the high level's 9-D action):

========================  ==========================================================
field                     handling
========================  ==========================================================
``v_x`` [m/s]             clipped to ``config.v_x_range``; non-finite: ``ValueError``
``yaw_rate`` [rad/s]      clipped to ``config.yaw_rate_range``; non-finite: error
``gripper``               in [0, 1], clipped; >= 0.5 closes; non-finite: error
``ee_delta`` (6,)         translation [m] + rotation vector [rad] in the heading
                          frame, accumulated into the target; non-finite: error
``ee_target`` (SE3)       absolute target in the heading frame of the base reference
========================  ==========================================================

The end-effector target lives in the *command frame*: a planar pose (position, yaw)
that integrates the velocity command exactly, so the target walks with the robot when
it is told to walk and stays fixed in the world when it stands (the base reference,
which also follows the measured base to avoid wind-up, would drag the target along).
Before it reaches the QP it is projected onto a reachable set: a shell around the
shoulder and a height band above the ground (wider in full-body mode, where the legs
squat and the base pitches). Base height and pitch are low-weight tasks bounded by hard
limits (``height_bounds``, ``pitch_limit``, knee and hip heights); ``non_full_body=True``
locks them to nominal with a high weight and uses the arm-only reach set, for the
paper's ablation. While standing, the base is anchored over the feet and the CoM is kept
inside the support polygon.

When the QP is infeasible, the state bounds (base height and pitch, knee and hip
heights, support polygon; then the joint-limit bounds) are relaxed and the QP re-solved
(``ControlOutput.relaxed``): a bound that cannot be met within one look-ahead, e.g. a
knee's after a hard touch-down, must not cost the robot its balance controller. When
even that fails (solver failure after a cold retry), :meth:`compute` returns
``status="qp_failed"`` and a safe command: joint PD toward the last good posture plus
the nonlinear-effects torque; a caller (the RL fallback) can act on the status.

With the compiled kernels on (:mod:`wbc_qp._compiled`), everything between the Pinocchio
update and the QP build (the gait switch, base reference, command frame, footholds,
swing curves and the EE target) runs as one numba kernel over arrays
(:mod:`wbc_qp.locomotion._walk_core`) instead of the locomotion classes, with the same
numbers; the classes stay the reference path. The objects this controller exposes
(:attr:`~LeggedManipulatorController.gait_switch`, ``base_ref``, ``frame``) are current
whenever read: the schedule is advanced in the scheduler's own arrays, and the base
reference's and command frame's few numbers are copied into them when they are asked for
(and back before the next tick, so a caller may change them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.base_bounds import BaseBounds
from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.constraints.point_contact import PointContact
from wbc_qp.constraints.support_polygon import SupportPolygon
from wbc_qp.controllers._lanes import Backoff
from wbc_qp.controllers._legged_lane import LeggedLane
from wbc_qp.controllers.legged_config import LeggedManipulatorConfig
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.inverse_dynamics import InverseDynamicsQP
from wbc_qp.locomotion import (
    BaseReference,
    CommandFrame,
    FootholdPlanner,
    Gait,
    GaitScheduler,
    GaitSwitch,
    ReachSet,
    SwingTrajectory,
)
from wbc_qp.locomotion import _gait_core as gc
from wbc_qp.locomotion import _walk_core as wc
from wbc_qp.locomotion.base_reference import BaseTarget
from wbc_qp.locomotion.command_frame import rz as _rz
from wbc_qp.model import RobotModel
from wbc_qp.solvers.daqp_solver import DaqpSolver
from wbc_qp.solvers.proxqp_solver import ProxQPSolver
from wbc_qp.tasks.base_task import BaseTask
from wbc_qp.tasks.contact_force_task import ContactForceTask
from wbc_qp.tasks.frame_task import FramePositionTask, FrameTask
from wbc_qp.tasks.posture_task import PostureTask
from wbc_qp.tasks.task import _as_rows

#: an empty packed table: no deferred frame batches for ``walk_legged_tick`` to run
_NO_TABLE = np.zeros(0, dtype=np.int64)


def _finite(name: str, value, shape=()) -> np.ndarray | float:
    if shape == () and type(value) is float and math.isfinite(value):
        return value  # the common case without numpy's per-call overhead
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ConfigurationError(f"{name} must have shape {shape}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite; got {value!r}")
    return arr


@dataclass(slots=True)
class ControlOutput:
    """One tick's result.

    Attributes:
        tau: actuated torques (na,) in [N m], order of ``robot.actuated_joints``.
        status: ``"ok"`` or ``"qp_failed"`` (safe command returned).
        stance: legs in stance this tick.
        ee_target: the (projected) world end-effector target this tick.
        projected: whether the requested target was moved onto the reachable set.
        cold_retry: whether the QP needed a cold re-solve.
        relaxed: 0 when every constraint held; 1 when the state bounds (base height and
            pitch, knee and hip heights, support polygon) were relaxed to make the QP
            feasible, 2 when the joint-limit bounds were relaxed too (see
            :meth:`InverseDynamicsQP.build`). The torques are a solved QP's either way.
    """

    tau: np.ndarray
    status: str
    stance: tuple[str, ...]
    ee_target: pin.SE3
    projected: bool
    cold_retry: bool
    relaxed: int = 0


class LeggedManipulatorController:
    """Whole-body controller of a legged manipulator (floating base, legs, arm, gripper).

    Its locomotion reference is three parts of :mod:`wbc_qp.locomotion`, public so that
    another owner (a learned policy walking to the same clock) can read them and hand
    them back: :attr:`gait_switch` (the stand/trot schedule, :class:`GaitSwitch`),
    :attr:`base_ref` (the base pose reference, anchored over the feet while standing,
    :class:`BaseReference`) and :attr:`frame` (the command frame holding the EE target,
    :class:`CommandFrame`). :attr:`ref_xy` and :attr:`ref_yaw` are this tick's base
    reference.

    Args:
        robot: floating-base robot model (its ``actuated_joints`` get the torques).
        config: frames, gains and limits.
        q0: initial configuration (posture reference and initial targets).
        non_full_body: lock base height and pitch to nominal (arm-only reach).
    """

    def __init__(
        self,
        robot: RobotModel,
        config: LeggedManipulatorConfig,
        q0: np.ndarray,
        non_full_body: bool = False,
    ) -> None:
        if not robot.floating_base:
            raise ConfigurationError("LeggedManipulatorController needs a floating-base robot")
        self.robot, self.cfg, self.non_full_body = robot, config, bool(non_full_body)
        cfg = config
        q0 = _finite("q0", q0, (robot.nq,))
        robot.update(q0, np.zeros(robot.nv))
        self.legs = tuple(cfg.feet)
        self.base = BaseTask(robot, cfg.base_frame, cfg.base.weight, cfg.base.kp, cfg.base.kd)
        self.ee = FrameTask(
            robot, cfg.ee_frame, cfg.ee.weight[:3], cfg.ee.weight[3:], cfg.ee.kp, cfg.ee.kd
        )
        self.feet = {
            leg: FramePositionTask(robot, f, 0.0, kp=cfg.swing.kp, kd=cfg.swing.kd)
            for leg, f in cfg.feet.items()
        }
        self.posture = PostureTask(robot, self._posture_weights(), cfg.posture_kp, cfg.posture_kd)
        q_ref = q0.copy()
        for name, val in zip(cfg.arm_joints, cfg.arm_posture, strict=False):
            q_ref[robot.model.joints[robot.model.getJointId(name)].idx_q] = val
        self.posture.set_target(q_ref)
        self.q_nominal = q0.copy()
        contacts = []
        for leg, frame in cfg.feet.items():
            contact = PointContact(robot, frame, mu=cfg.mu, fmin=cfg.fmin, fmax=cfg.fmax)
            contact.name = leg
            contacts.append(contact)
        mass = float(sum(i.mass for i in robot.model.inertias))
        self.force_task = ContactForceTask(cfg.force_weight, mass)
        self.support = SupportPolygon(robot, cfg.support_margin)
        ground0 = float(
            np.mean(
                [robot.frame_placement(robot.frame_id(f)).translation[2] for f in cfg.feet.values()]
            )
            - cfg.foot_radius
        )
        knees = {f: (ground0 + cfg.knee_clearance, np.inf) for f in cfg.knee_frames}
        knees.update(
            {f: (ground0 + cfg.hip_height[0], ground0 + cfg.hip_height[1]) for f in cfg.hip_frames}
        )
        self.bounds = BaseBounds(
            robot,
            cfg.base_frame,
            cfg.height_bounds,
            (-cfg.pitch_limit, cfg.pitch_limit),
            height_frames=knees,
        )
        self.qp = InverseDynamicsQP(
            robot,
            [self.base, self.ee, self.posture, *self.feet.values()],
            contacts,
            self.force_task,
            JointLimits(robot, dt=cfg.dt, margin=cfg.joint_limit_margin),
            inequalities=[self.bounds, self.support],
        )
        if cfg.solver == "daqp":
            self.solver: ProxQPSolver | DaqpSolver = DaqpSolver()
        elif cfg.solver == "proxqp":
            self.solver = ProxQPSolver(
                eps_abs=cfg.eps_abs, max_iter=cfg.qp_max_iter, max_iter_in=cfg.qp_max_iter_in
            )
        else:
            raise ConfigurationError(f"solver must be 'proxqp' or 'daqp'; got {cfg.solver!r}")
        trot = None
        if cfg.trot_pairs:
            trot = Gait.trot(cfg.trot_pairs, period=cfg.gait_period, duty=cfg.duty)
        #: the stand/trot schedule, switched by the velocity command
        self.gait_switch = GaitSwitch(Gait.stand(self.legs), trot, ramp_duration=cfg.contact_ramp)
        self._scheduler = self.gait_switch.scheduler
        base_pl = robot.frame_placement(self.base.frame_id)
        feet0 = {
            leg: robot.frame_placement(robot.frame_id(f)).translation for leg, f in cfg.feet.items()
        }
        yaw0 = float(np.arctan2(base_pl.rotation[1, 0], base_pl.rotation[0, 0]))
        hips = {leg: (_rz(yaw0).T @ (p - base_pl.translation))[:2] for leg, p in feet0.items()}
        self.ground = float(np.mean([p[2] for p in feet0.values()]) - cfg.foot_radius)
        self.planner = FootholdPlanner(
            {leg: np.r_[h, 0.0] for leg, h in hips.items()},
            k_v=cfg.raibert_gain,
            max_step=cfg.max_step,
            ground_height=self.ground,
            foot_height=cfg.foot_radius,
        )
        self._base_ref = BaseReference(
            v_x_range=cfg.v_x_range, v_y_range=(0.0, 0.0), yaw_rate_range=cfg.yaw_rate_range
        )
        self._base_ref.reset(base_pl.translation, yaw0)
        self._base_ref.set_anchor(base_pl.translation, yaw0, np.array(list(feet0.values())))
        self._ref_xy, self._ref_yaw = base_pl.translation[:2].copy(), yaw0
        self._swings: dict[str, SwingTrajectory] = {}
        #: the command and gait time of the last foothold re-plan
        self._planned_command: tuple[float, float] = (math.nan, math.nan)
        self._planned_at = -math.inf
        self.v_x = self.yaw_rate = 0.0
        self.gripper_closed = False
        self.ee_integral = np.zeros(3)
        # The EE reference lives in arrays the compiled tick writes in place: the
        # reference in the command frame (ee_ref_rel), the world reference (ee_ref),
        # held by one SE3 that becomes the EE task's target (its translation and
        # rotation are views of its own storage), its velocity and the world goal.
        self._ref_p, self._ref_R = np.zeros(3), np.eye(3)
        self._ee_target = pin.SE3.Identity()
        self._target_p, self._target_R = self._ee_target.translation, self._ee_target.rotation
        self._target_p[0] = 1.0  # are they views? (else the tick takes the numpy path)
        self._se3_views = bool(self._ee_target.translation[0] == 1.0)
        self._target_v, self._goal = np.zeros(6), np.zeros(12)
        # the world goal (the compiled tick's, as the SE3 a tick's output copies)
        self._goal_se3 = pin.SE3.Identity()
        self._goal_p, self._goal_R = self._goal_se3.translation, self._goal_se3.rotation
        # the base task's target, written in place the same way
        self._base_target = pin.SE3.Identity()
        self._base_p, self._base_R = self._base_target.translation, self._base_target.rotation
        self._base_v = np.zeros(6)
        self.ee_ref = robot.frame_placement(self.ee.frame_id)
        self._arm_v = np.array(
            [robot.model.joints[robot.model.getJointId(j)].idx_v for j in cfg.arm_joints], dtype=int
        )
        self._arm_a = np.array(
            [int(np.flatnonzero(robot.actuated_v == i)[0]) for i in self._arm_v], dtype=int
        )
        self._arm_friction = robot.model.friction[self._arm_v].copy()
        self._friction_out = np.zeros(robot.na)
        #: whether a plain tick's QP may be built, solved and turned into torques by one
        #: kernel (:class:`LeggedLane`, one per stance; off: the kernels one by one, for
        #: the tests that compare the two), the lanes, and the tries to make them
        self._lane = True
        #: whether, while the stance holds, the locomotion kernel and the lane run as one
        #: call (:meth:`LeggedLane.run_walking`; off: two, for side-by-side timing)
        self._walk_lane = True
        self._lanes: dict[tuple[str, ...], LeggedLane] = {}
        self._lane_wait = Backoff()
        grip_q = [
            robot.model.joints[robot.model.getJointId(name)].idx_q for name in cfg.gripper_joints
        ]
        for name in ("gripper_open", "gripper_closed"):
            if len(getattr(cfg, name)) != len(grip_q):
                raise ConfigurationError(
                    f"{name} must hold one position per gripper joint ({len(grip_q)}); "
                    f"got {getattr(cfg, name)!r}"
                )
        #: the gripper joints' posture-target entries and their (open, closed) values
        grip = (np.array(cfg.gripper_open, float), np.array(cfg.gripper_closed, float))
        self._grip = (np.array(grip_q, dtype=np.int64), grip) if grip_q else None
        self._foot_rows = np.array([robot.frame_id(f) for f in cfg.feet.values()], dtype=np.int64)
        #: the arm's shoulder in the command frame [m] (the reach set's centre)
        self.shoulder_rel = np.zeros(3)
        if cfg.arm_base_frame:
            sh = robot.frame_placement(robot.frame_id(cfg.arm_base_frame)).translation
            self.shoulder_rel = _rz(yaw0).T @ (sh - np.r_[base_pl.translation[:2], self.ground])
        self._shoulder = tuple(self.shoulder_rel.tolist())
        #: the command frame, holding the EE target (it starts at the base, on the ground)
        self._frame = CommandFrame(self.shoulder_rel)
        self._frame.reset(
            base_pl.translation[0],
            base_pl.translation[1],
            yaw0,
            self.ground,
            robot.frame_placement(self.ee.frame_id),
        )
        self.ee_ref_rel = self._frame.ee_rel
        #: the stance feet's frame names per stance (the support polygon's)
        self._stance_frames: dict[tuple[str, ...], tuple[str, ...]] = {}
        #: the compiled tick's arrays (made on its first tick) and which path ran last
        self._walk: dict | None = None
        self._path = "reference"
        #: who holds the base reference's and command frame's current state: "objects"
        #: (the classes) or "arrays" (the compiled tick's, copied out on demand)
        self._owner = "objects"
        self.set_mode(self.non_full_body)

    # ----------------------------------------------------------------- state
    @property
    def base_ref(self) -> BaseReference:
        """The base pose reference (anchored over the feet while standing), current."""
        self._objects_current()
        return self._base_ref

    @property
    def frame(self) -> CommandFrame:
        """The command frame, holding the EE target, current."""
        self._objects_current()
        return self._frame

    @property
    def ref_xy(self) -> np.ndarray:
        """The base reference position (x, y) [m] of the last tick, world."""
        if self._owner == "arrays":
            bf = self._walk["bf"]
            return np.array((bf[wc.B_X], bf[wc.B_Y]))
        return self._ref_xy

    @property
    def ref_yaw(self) -> float:
        """The base reference yaw [rad] of the last tick."""
        if self._owner == "arrays":
            return float(self._walk["bf"][wc.B_YAW])
        return self._ref_yaw

    def _objects_current(self) -> None:
        """Copy the compiled tick's base reference and command frame into the objects.

        From then on the objects hold the state (a caller may change them); the next
        compiled tick reads it back.
        """
        if self._owner != "arrays":
            return
        x, y, yaw, vx, vy, wz = self._walk["bf"][: wc.B_WZ + 1].tolist()
        self._base_ref._target = BaseTarget(np.array((x, y)), yaw, np.array((vx, vy)), wz)
        self._ref_xy, self._ref_yaw = np.array((x, y)), yaw
        fx, fy, fyaw = self._walk["bf"][wc.F_X : wc.F_YAW + 1].tolist()
        self._frame.xy, self._frame.yaw = np.array((fx, fy)), fyaw
        self._owner = "objects"

    @property
    def gait(self) -> GaitScheduler:
        """The gait schedule (read-only: :attr:`gait_switch` advances it every tick)."""
        return self._scheduler

    @property
    def ee_rel(self) -> pin.SE3:
        """The commanded EE target in the command frame (:attr:`frame`'s ``ee_rel``)."""
        return self._frame.ee_rel

    @property
    def ee_ref(self) -> pin.SE3:
        """The rate-limited EE reference in the world (the EE task's target), a copy."""
        return pin.SE3(self._target_R, self._target_p)

    @ee_ref.setter
    def ee_ref(self, value: pin.SE3) -> None:
        self._target_p[:] = value.translation
        self._target_R[:] = value.rotation

    @property
    def ee_ref_rel(self) -> pin.SE3:
        """The rate-limited EE reference in the command frame (it walks with it), a copy."""
        return pin.SE3(self._ref_R, self._ref_p)

    @ee_ref_rel.setter
    def ee_ref_rel(self, value: pin.SE3) -> None:
        self._ref_p[:] = value.translation
        self._ref_R[:] = value.rotation

    @property
    def base_offset(self) -> np.ndarray:
        """Base (x, y) [m] relative to the feet centroid, heading frame: the standing anchor."""
        return self._base_ref.anchor_offset

    @property
    def reach(self) -> ReachSet:
        """Where the EE target is projected to, in the command frame (mode dependent)."""
        cfg = self.cfg
        if self.non_full_body:
            return ReachSet(cfg.reach_radius_locked, cfg.reach_height_locked)
        return ReachSet(cfg.reach_radius, cfg.reach_height)

    def take_over_ee_target(self, ee_world: pin.SE3) -> None:
        """Aim at the world placement ``ee_world``, the rate-limited reference already there.

        For a handover: the target another controller was holding becomes this one's,
        without a rate-limited move from where this controller's reference was.

        Raises:
            ConfigurationError: if ``ee_world`` is not a ``pinocchio.SE3``.
        """
        self.frame.set_ee_target(ee_world)
        self.ee_ref_rel = self.frame.ee_rel

    # ----------------------------------------------------------------- commands
    def _posture_weights(self) -> np.ndarray:
        cfg, robot = self.cfg, self.robot
        w = np.full(robot.nv - 6, cfg.posture_weights.get("legs", 0.01))
        for group, names in (("arm", cfg.arm_joints), ("gripper", cfg.gripper_joints)):
            for name in names:
                w[robot.model.joints[robot.model.getJointId(name)].idx_v - 6] = (
                    cfg.posture_weights.get(group, 0.1)
                )
        return w

    def set_mode(self, non_full_body: bool) -> None:
        """Switch between full-body (legs help reach) and locked base height/pitch."""
        self.non_full_body = bool(non_full_body)
        cfg = self.cfg
        w = np.array(cfg.base.weight, dtype=float)
        if self.non_full_body:
            w[2] = w[4] = cfg.locked_weight
        else:
            w[2], w[4] = cfg.full_body_height_weight, cfg.full_body_pitch_weight
        gains = cfg.walking_base
        walk = np.array(gains.weight, dtype=float)
        if self.non_full_body:
            walk[2] = walk[4] = cfg.locked_weight
        else:
            walk[2], walk[4] = cfg.walking_height_weight, cfg.walking_pitch_weight
        self._walk_weights = walk
        self._gains = {
            False: (
                np.array(cfg.base.kp, float) * np.ones(6),
                np.array(cfg.base.kd, float) * np.ones(6),
            ),
            True: (np.array(gains.kp, float) * np.ones(6), np.array(gains.kd, float) * np.ones(6)),
        }
        if self.non_full_body:
            w[0] = w[1] = cfg.locked_xy_weight
        self._stand_weights = w
        self._walking = None
        self._apply_base_weights(False)
        r_lo, r_hi = cfg.reach_radius_locked if self.non_full_body else cfg.reach_radius
        z_lo, z_hi = cfg.reach_height_locked if self.non_full_body else cfg.reach_height
        #: the reach set for the compiled tick: shoulder (3), radii (2), heights (2)
        self._reach_buf = np.array([*self._shoulder, r_lo, r_hi, z_lo, z_hi], dtype=float)

    def _apply_base_weights(self, walking: bool) -> None:
        """Standing: ``base`` gains, low height/pitch weights in full-body mode.

        Walking: ``walking_base`` gains (stiffer velocity tracking), with
        ``walking_height_weight`` / ``walking_pitch_weight`` (full body) or the locked
        weight, and the EE weights scaled by ``walking_ee_weight_scale``.
        """
        if walking is not self._walking:
            self._walking = walking
            self.base.set_weight(self._walk_weights if walking else self._stand_weights)
            self.base.kp, self.base.kd = (g.copy() for g in self._gains[walking])
            w = np.array(self.cfg.ee.weight, dtype=float)
            self.ee.set_weight(w * self.cfg.walking_ee_weight_scale if walking else w)

    def set_command(
        self,
        v_x: float = 0.0,
        yaw_rate: float = 0.0,
        gripper: float | None = None,
        ee_delta: np.ndarray | None = None,
        ee_target: pin.SE3 | None = None,
    ) -> None:
        """Set the high-level command (see the module doc for each field's handling).

        Every field is checked before any is applied: a rejected command changes nothing.

        Raises:
            ConfigurationError: naming the field, if one is not finite, ``ee_delta`` is not
                (6,), or ``ee_target`` is not a finite pinocchio.SE3 with a rotation.
        """
        v_x = float(_finite("v_x", v_x))
        yaw_rate = float(_finite("yaw_rate", yaw_rate))
        grip = None if gripper is None else float(_finite("gripper", gripper))
        delta = None if ee_delta is None else _finite("ee_delta", ee_delta, (6,))
        if ee_target is not None:
            if not isinstance(ee_target, pin.SE3):
                raise ConfigurationError("ee_target must be a pinocchio.SE3 (heading frame)")
            R = ee_target.rotation
            if not (
                np.isfinite(ee_target.homogeneous).all()
                and np.allclose(R.T @ R, np.eye(3), atol=1e-6)
                and np.linalg.det(R) > 0
            ):
                raise ConfigurationError(
                    "ee_target must be finite with a proper rotation (R^T R = I, det R = 1); "
                    f"got {ee_target.homogeneous.tolist()}"
                )
        self.v_x = min(max(v_x, self.cfg.v_x_range[0]), self.cfg.v_x_range[1])
        self.yaw_rate = min(max(yaw_rate, self.cfg.yaw_rate_range[0]), self.cfg.yaw_rate_range[1])
        if grip is not None:
            self.gripper_closed = min(max(grip, 0.0), 1.0) >= 0.5
        if ee_target is not None:
            self._frame.ee_rel = ee_target.copy()
        if delta is not None:
            self._frame.apply_delta(delta)

    # ----------------------------------------------------------------- helpers
    def _project(self, rel: pin.SE3) -> tuple[pin.SE3, bool]:
        cfg = self.cfg
        r_lo, r_hi = cfg.reach_radius_locked if self.non_full_body else cfg.reach_radius
        z_lo, z_hi = cfg.reach_height_locked if self.non_full_body else cfg.reach_height
        t = rel.translation.tolist()
        p = list(t)
        p[2] = min(max(p[2], z_lo), z_hi)
        s0, s1, s2 = self._shoulder
        d = (p[0] - s0, p[1] - s1, p[2] - s2)
        dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if dist > r_hi or dist < r_lo:
            k = min(max(dist, r_lo), r_hi) / max(dist, 1e-9)
            p = [s0 + d[0] * k, s1 + d[1] * k, min(max(s2 + d[2] * k, z_lo), z_hi)]
        # np.allclose(p, t, atol=1e-9) without its overhead (both finite)
        projected = (
            abs(p[0] - t[0]) > 1e-9 + 1e-5 * abs(t[0])
            or abs(p[1] - t[1]) > 1e-9 + 1e-5 * abs(t[1])
            or abs(p[2] - t[2]) > 1e-9 + 1e-5 * abs(t[2])
        )
        if not projected:
            return rel, False
        return pin.SE3(rel.rotation, np.array(p)), True

    def _track_ee(self, goal_rel: pin.SE3) -> None:
        """Move the EE reference toward ``goal_rel`` (command frame) under the rate limits.

        The limits act in the command frame, so a walking robot's target, which moves
        with the command frame, is not held back to ``ee_max_speed`` in the world. The
        reference's world velocity adds the frame's commanded twist.
        """
        cfg, ref = self.cfg, self.ee_ref_rel
        dp = goal_rel.translation - ref.translation
        dist = math.sqrt(float(dp @ dp))
        max_p = cfg.ee_max_speed * cfg.dt
        step_p = dp if dist <= max_p else dp * (max_p / dist)
        dr = pin.log3(goal_rel.rotation @ ref.rotation.T)
        ang = math.sqrt(float(dr @ dr))
        max_r = cfg.ee_max_angular_speed * cfg.dt
        step_r = dr if ang <= max_r else dr * (max_r / ang)
        self.ee_ref_rel = pin.SE3(pin.exp3(step_r) @ ref.rotation, ref.translation + step_p)
        heading = self._frame.placement()
        self.ee_ref = heading * self.ee_ref_rel
        R = heading.rotation
        wz = self.yaw_rate
        lever = self.ee_ref.translation - heading.translation
        lin = R @ (step_p / cfg.dt) + R[:, 0] * self.v_x
        lin[0] -= wz * lever[1]  # + (0, 0, wz) x lever
        lin[1] += wz * lever[0]
        ang = R @ (step_r / cfg.dt)
        ang[2] += wz
        self.ee.set_target(self.ee_ref)
        self.ee.target_velocity = np.concatenate((lin, ang))

    def _ee_tick(self, robot: RobotModel) -> tuple[pin.SE3, bool]:
        """Step the EE reference, its velocity and integral; return (world goal, projected).

        The commanded target (:attr:`frame`'s ``ee_rel``) is projected onto the reach set,
        the rate-limited reference steps toward it (:meth:`_track_ee`) and, with
        ``ee_ki`` > 0, the integral of the world position error feeds the EE task's
        acceleration. (The compiled tick does the same in ``_kernels.ee_step``.)
        """
        cfg = self.cfg
        target_rel, projected = self._project(self._frame.ee_rel)
        self._track_ee(target_rel)
        ee_world = self._frame.placement() * target_rel
        if cfg.ee_ki > 0:
            # in floats (np.clip's numbers): a handful of (3,) numpy calls cost ~10 us here
            tx, ty, tz = self.ee.target.translation.tolist()
            px, py, pz = robot.frame_placement(self.ee.frame_id).translation.tolist()
            ex, ey, ez = tx - px, ty - py, tz - pz
            acc = self.ee.target_acceleration
            if ex * ex + ey * ey + ez * ez > 0.08**2:
                # integrate only near the target; far from it forget it: an integral
                # wound up and left on is a constant push of up to ki * limit
                # (20 m/s^2) in a stale direction
                self.ee_integral[:] = 0.0
                acc[0] = acc[1] = acc[2] = cfg.ee_ki * 0.0
            else:
                lim, dt, ki = cfg.ee_integral_limit, cfg.dt, cfg.ee_ki
                integral = self.ee_integral
                for i, e in enumerate((ex, ey, ez)):
                    x = min(max(float(integral[i]) + e * dt, -lim), lim)
                    integral[i] = x
                    acc[i] = ki * x
        return ee_world, projected

    # ----------------------------------------------------------------- tick
    def _reference_tick(self, robot: RobotModel) -> tuple[tuple[str, ...], pin.SE3, bool]:
        """Step the locomotion reference and the EE target by the library's classes (one tick).

        Returns the stance legs, the EE goal in the world and whether it was projected.
        """
        cfg = self.cfg
        self._objects_current()
        if self._path != "reference":
            self._switch_path("reference")
        self.gait_switch.update(self.v_x, self.yaw_rate, cfg.dt)
        gait = self._scheduler
        base_pl = robot.frame_placement(self.base.frame_id)
        R_base = base_pl.rotation
        yaw = math.atan2(R_base[1, 0], R_base[0, 0])
        ref = self._base_ref.update(
            cfg.dt,
            v_x=self.v_x,
            yaw_rate=self.yaw_rate,
            measured_position=base_pl.translation,
            measured_yaw=yaw,
        )
        self._ref_xy, self._ref_yaw = np.asarray(ref.position[:2], float), float(ref.yaw)
        self._frame.integrate(self.v_x, self.yaw_rate, cfg.dt)
        if self.gait_switch.standing:
            # Standing: anchor the base over the feet. The walking reference follows the
            # measured base (anti-windup), which would let a reaching arm drag the base
            # forward until the robot tips over its front feet.
            feet = robot.frame_poses()[self._foot_rows, 9:11]
            self._ref_xy = self._base_ref.anchor(feet)
            if self._walking:
                # just stopped: the command frame (the EE target's) settles where the
                # robot stands, not where the walk's reference ended up
                self._frame.move_to(self._ref_xy, self._ref_yaw)
            self._apply_base_weights(False)
        else:
            # Walking: the command frame, integrated open loop, is held near the base
            # reference (itself held near the measured base), so the EE target fixed in
            # it stays in reach of a base that lags (a push, turning while walking back).
            self._frame.hold_near(self._ref_xy, self._ref_yaw, *cfg.command_frame_max_error)
            self._apply_base_weights(True)
        height = cfg.base_height + self.ground
        if self._se3_views:
            # written in place into the controller's own target (a few scalar writes
            # against ~15 us for a new SE3 and its arrays)
            c, s = math.cos(self._ref_yaw), math.sin(self._ref_yaw)
            R, p, vel = self._base_R, self._base_p, self._base_v
            R[0, 0], R[0, 1], R[1, 0], R[1, 1] = c, -s, s, c
            p[0], p[1], p[2] = self._ref_xy[0], self._ref_xy[1], height
            vel[0], vel[1], vel[5] = ref.velocity[0], ref.velocity[1], ref.yaw_rate
            self.base.target = self._base_target
            self.base.target_velocity_world = vel
        else:
            # set_target's own copies are not needed: both values are new every tick
            self.base.target = pin.SE3(
                _rz(self._ref_yaw), np.array([self._ref_xy[0], self._ref_xy[1], height])
            )
            self.base.target_velocity_world = np.array(
                [ref.velocity[0], ref.velocity[1], 0.0, 0.0, 0.0, ref.yaw_rate]
            )
        # feet
        stance = gait.stance_legs()
        swing_T = gait.gait.swing_duration
        command = (self.v_x, self.yaw_rate)
        replan = (
            command != self._planned_command
            or gait.time - self._planned_at >= cfg.foothold_replan_period - 1e-9
        )
        if replan:
            self._planned_command, self._planned_at = command, gait.time
        for leg in self.legs:
            task = self.feet[leg]
            if leg in stance:
                self._swings.pop(leg, None)
                if task.enabled:
                    task.set_weight(0.0)
                self.qp.contacts[leg].set_force_scale(gait.force_scale(leg))
                continue
            phase = gait.swing_phase(leg)
            if leg not in self._swings or replan:
                kw = dict(
                    base_position=base_pl.translation,
                    base_yaw=yaw,
                    base_velocity=robot.frame_velocity(self.base.frame_id)[:3],
                    command_velocity=np.array([self.v_x, 0.0]),
                    command_yaw_rate=self.yaw_rate,
                    time_to_touchdown=gait.time_to_touchdown(leg),
                    stance_duration=gait.gait.stance_duration,
                )
                if leg not in self._swings:
                    self.planner.reset()
                    start = robot.frame_placement(task.frame_id).translation.copy()
                    target = self.planner.plan(leg, **kw).position
                    self._swings[leg] = SwingTrajectory(start, target, swing_T, cfg.swing_height)
                else:
                    foothold = self.planner.target(leg, phase, **kw)
                    self._swings[leg].retarget(foothold.position, phase)
            s = self._swings[leg].evaluate(phase)
            task.set_target_position(s.position)
            task.target_velocity = s.velocity
            task.target_acceleration = s.acceleration
            if not task.enabled:
                task.set_weight(cfg.swing.weight)
        ee_world, projected = self._ee_tick(robot)
        return stance, ee_world, projected

    def _walk_arrays(self) -> dict:
        """Return the compiled tick's arrays (:mod:`wbc_qp.locomotion._walk_core`)."""
        cfg, robot, planner, ref = self.cfg, self.robot, self.planner, self._base_ref
        n = len(self.legs)
        prm = np.zeros(wc.PRM_SIZE)
        ranges = ref._ranges
        max_yaw = ref._max_yaw_error
        prm[wc.P_DT], prm[wc.P_MAX_POS] = cfg.dt, ref.max_position_error
        prm[wc.P_MAX_YAW] = math.nan if max_yaw is None else max_yaw
        prm[wc.P_VX_LO : wc.P_WZ_HI + 1] = (*ranges["v_x"], *ranges["v_y"], *ranges["yaw_rate"])
        prm[wc.P_FRAME_DIST], prm[wc.P_FRAME_YAW] = cfg.command_frame_max_error
        prm[wc.P_BASE_Z] = cfg.base_height + self.ground
        prm[wc.P_REPLAN], prm[wc.P_SWING_H] = cfg.foothold_replan_period, cfg.swing_height
        prm[wc.P_KV], prm[wc.P_MAX_STEP] = planner._k_v, planner.max_step
        prm[wc.P_GROUND], prm[wc.P_FOOT_H] = self.ground, planner.foot_height
        prm[wc.P_FREEZE] = planner.freeze_fraction
        prm[wc.P_EE_MAX_P] = cfg.ee_max_speed * cfg.dt
        prm[wc.P_EE_MAX_R] = cfg.ee_max_angular_speed * cfg.dt
        prm[wc.P_KI], prm[wc.P_KI_LIMIT] = cfg.ee_ki, cfg.ee_integral_limit
        bf = np.zeros(wc.BF_SIZE)
        bf[wc.PLAN_VX] = bf[wc.PLAN_WZ] = math.nan
        bf[wc.PLAN_AT] = -math.inf
        foot_v, foot_a = np.zeros((n, 3)), np.zeros((n, 3))
        return {
            "prm": prm,
            "bf": bf,
            "hips": np.array([planner.hip_offset(leg) for leg in self.legs]),
            "swm": np.zeros((n, wc.SWM_SIZE)),
            "swh": np.zeros((n, 13)),
            "swv": np.zeros((n, 2, 7)),
            "foot_p": np.zeros((n, 3)),
            "foot_v": foot_v,
            "foot_a": foot_a,
            "rows_v": list(foot_v),
            "rows_a": list(foot_a),
            "tasks": [self.feet[leg] for leg in self.legs],
            "contacts": [self.qp.contacts[leg] for leg in self.legs],
            "base_fid": self.base.frame_id,
            "ee_fid": self.ee.frame_id,
            "fids": self._foot_rows,
            "robot": robot,
            "key": None,
            "offset": None,
            "rel": None,
            "mask": -1,
            "split": [],
            "foot_w": [None] * n,
            "stance": (),
            "foot_on": [task.enabled for task in (self.feet[leg] for leg in self.legs)],
            "static": None,
            "table": None,
        }

    def _switch_path(self, path: str) -> None:
        """Hand the swing and re-plan state between the compiled tick and the classes.

        The swing curves live in one or the other; on a change of path the legs in swing
        start new curves from where their feet are (as after a lift-off).
        """
        w = self._walk
        if w is not None:
            bf = w["bf"]
            if path == "compiled":
                bf[wc.PLAN_VX], bf[wc.PLAN_WZ] = self._planned_command
                bf[wc.PLAN_AT] = self._planned_at
            else:
                self._planned_command = (float(bf[wc.PLAN_VX]), float(bf[wc.PLAN_WZ]))
                self._planned_at = float(bf[wc.PLAN_AT])
            w["swm"][:, wc.S_ACTIVE] = 0.0
            w["foot_on"] = [task.enabled for task in w["tasks"]]
            w["mask"] = -1
        self._swings.clear()
        self.planner.reset()
        self._path = path

    def _walk_tick(self, robot: RobotModel, v: np.ndarray) -> tuple[tuple[str, ...], pin.SE3, bool]:
        """:meth:`_reference_tick` compiled: one kernel over arrays, the same numbers."""
        w, per_tick = self._walk_inputs(robot, v)
        return self._walk_outputs(w, self._walk_kernel(w, per_tick))

    @staticmethod
    def _walk_kernel(w: dict, per_tick: tuple) -> int:
        """Run the locomotion kernel on ``_walk_inputs``' arrays; return its flags."""
        if w["table"] is not None:
            return wc.walk_tick_packed(w["table"], *per_tick)
        return wc.walk_tick(*w["static"], *per_tick)  # pragma: no cover - the arrays pack

    def _walk_inputs(self, robot: RobotModel, v: np.ndarray) -> tuple[dict, tuple]:
        """Return the compiled tick's arrays and per-tick arguments, the state handed in."""
        w = self._walk
        if w is None or w["robot"] is not robot:
            self._objects_current()  # (the old arrays' state, before they go)
            w = self._walk = self._walk_arrays()
            self._path = "reference"
        if self._path != "compiled":
            self._switch_path("compiled")
        bf, frame = w["bf"], self._frame
        if self._owner == "objects":
            # the base reference's and command frame's state in: they were handed out
            # (or ran the reference path) since the last compiled tick
            target = self._base_ref.target
            if target is None:
                bf[wc.B_HAS] = 0.0
            else:
                bf[wc.B_X], bf[wc.B_Y] = target.position.tolist()
                bf[wc.B_YAW], bf[wc.B_HAS] = target.yaw, 1.0
            bf[wc.F_X], bf[wc.F_Y] = frame.xy.tolist()
            bf[wc.F_YAW], bf[wc.F_GROUND] = frame.yaw, frame.ground
            self._owner = "arrays"
        offset = self._base_ref._anchor_offset
        if offset is not w["offset"]:  # set_anchor and take_over rebind it
            bf[wc.B_OX], bf[wc.B_OY] = offset.tolist()
            w["offset"] = offset
        bf[wc.WALKING] = 1.0 if self._walking else 0.0
        g = self._scheduler
        rel = frame.ee_rel
        if rel is not w["rel"]:  # the commanded target's views, made once per SE3
            w["rel"], w["rel_p"], w["rel_R"] = rel, rel.translation, rel.rotation
        ee = self.ee
        static = w["static"]
        key = w["key"]
        if (
            key is None
            or key[0] is not self._reach_buf
            or key[1] is not ee.target_acceleration
            or key[2] is not self.ee_integral
        ):
            # (re)bind the unchanging arguments: arrays the set-up or a user may rebind
            static = w["static"] = (
                self.gait_switch._sw,
                g._s,
                g._leg,
                g._par,
                g._off,
                g._wait,
                bf,
                w["prm"],
                w["hips"],
                w["fids"],
                w["swm"],
                w["swh"],
                w["swv"],
                w["foot_p"],
                w["foot_v"],
                w["foot_a"],
                self._base_R,
                self._base_p,
                self._base_v,
                self._reach_buf,
                self._ref_p,
                self._ref_R,
                self.ee_integral,
                self._target_p,
                self._target_R,
                self._target_v,
                ee.target_acceleration,
                self._goal,
                self._goal_p,
                self._goal_R,
                w["base_fid"],
                w["ee_fid"],
            )
            w["key"] = (self._reach_buf, ee.target_acceleration, self.ee_integral)
            w["table"] = _kernels.pack(wc.WALK_TICK_SPEC, static)
        per_tick = (
            robot.frame_poses(),
            robot.frame_jacobian(w["base_fid"]),
            v,
            w["rel_p"],
            w["rel_R"],
            self.v_x,
            self.yaw_rate,
        )
        return w, per_tick

    def _walk_outputs(self, w: dict, flags: int) -> tuple[tuple[str, ...], pin.SE3, bool]:
        """Set the tasks' targets and weights after the compiled tick; ``_walk_tick``'s result."""
        ee, g = self.ee, self._scheduler
        walking = bool(flags & 1)
        if walking is not self._walking:
            self._apply_base_weights(walking)
        base = self.base
        if base._target is not self._base_target:  # (the targets' own arrays, set in place)
            base.target = self._base_target
        base.target_velocity_world = self._base_v
        if ee._target is not self._ee_target:
            ee.target = self._ee_target
        ee.target_velocity = self._target_v
        # the feet: the foot tasks on and off at contact changes, the force ramps, the
        # swing feet's targets
        mask = int(flags >> 2)  # the stance mask (g._s[gc.MASK])
        tasks, on = w["tasks"], w["foot_on"]
        if mask != w["mask"]:
            weight, own = self.cfg.swing.weight, w["foot_w"]
            for i, task in enumerate(tasks):
                swing = not mask >> i & 1
                if swing is not on[i]:
                    value = weight if swing else 0.0
                    if task.weight is own[i]:
                        # the same array, written in place: the one-kernel lanes' tables
                        # point to it, so a contact change does not retire them
                        own[i][:] = _as_rows("weight", value, task.dim)
                    else:  # a weight array the controller did not make: from now on
                        task.set_weight(value)
                        own[i] = task.weight
                    on[i] = swing
            w["mask"] = mask
            w["split"] = [(i, bool(mask >> i & 1)) for i in range(len(tasks))]
            w["stance"] = g.stance_legs()
        forces, foot_p = g._leg[:, gc.FORCE].tolist(), w["foot_p"]
        contacts, rows_v, rows_a = w["contacts"], w["rows_v"], w["rows_a"]
        for i, stance in w["split"]:
            if stance:
                contacts[i].force_scale = forces[i]  # in [0, 1] (set_force_scale's clip)
            else:
                task = tasks[i]
                task._target.translation = foot_p[i]
                task.target_velocity = rows_v[i]
                task.target_acceleration = rows_a[i]
        return w["stance"], self._goal_se3.copy(), bool(flags & 2)

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        """Return the torques for state ``(q, v)`` (Pinocchio conventions)."""
        robot, cfg = self.robot, self.cfg
        fast = None
        w = self._walk
        # last tick's stance's lane: with it, the locomotion tick and the lane's run as
        # one kernel while the stance holds (LeggedLane.run_walking)
        lane = (
            self._lanes.get(w["stance"])
            if w is not None
            and self._walk_lane
            and self._lane
            and self._se3_views
            and _compiled.ENABLED
            else None
        )
        t_fb = robot._update(q, v, lane is not None)
        if lane is not None and (
            w["robot"] is not robot or self._path != "compiled" or not lane.holds(self)
        ):
            lane = None
        if t_fb is not None and lane is None:
            robot._fill_batches(t_fb)
            t_fb = None
        if lane is not None:
            w, per_tick = self._walk_inputs(robot, v)
            hand = None if w["table"] is None else lane.hand_table(w, self._scheduler._leg)
            if hand is None:
                if t_fb is not None:
                    robot._fill_batches(t_fb)
                flags = self._walk_kernel(w, per_tick)
            else:
                self._set_gripper()
                stance = w["stance"]
                self.support.set_stance(robot, self._stance_frames[stance])
                flags, fast = lane.run_walking(
                    self, w, per_tick, _NO_TABLE if t_fb is None else t_fb
                )
            if fast is None:
                stance, ee_world, projected = self._walk_outputs(w, flags)
            else:
                # what _walk_outputs leaves in Python state when nothing changed: the
                # stance contacts' force scales (the kernel wrote the lane's copies)
                forces = self._scheduler._leg[:, gc.FORCE].tolist()
                for contact, i in lane.hand[3]:  # (each stance leg's contact)
                    contact.force_scale = forces[i]
                ee_world, projected = self._goal_se3.copy(), bool(flags & 2)
        elif _compiled.ENABLED and self._se3_views:
            stance, ee_world, projected = self._walk_tick(robot, v)
        else:
            stance, ee_world, projected = self._reference_tick(robot)
        if fast is None:
            self._set_gripper()
            frames = self._stance_frames.get(stance)
            if frames is None:
                frames = self._stance_frames[stance] = tuple(cfg.feet[leg] for leg in stance)
            self.support.set_stance(robot, frames)
            if self._lane and _compiled.ENABLED:
                lane = self._lanes.get(stance)
                if lane is not None:
                    fast = lane.run(self) if lane.holds(self) else None
                    if fast is None:
                        del self._lanes[stance]
        if fast is None:
            sol = self.solver.solve(self.qp.build(stance, copy=False))
        else:
            sol = fast[0]
        relaxed = 0
        while not sol.ok and relaxed < cfg.max_relax:
            # Infeasible state bounds (a knee or hip height, the pitch, the support polygon
            # or a joint's velocity limit that cannot be met within the look-ahead, e.g.
            # right after a hard touch-down): re-solve with them relaxed, physics kept.
            relaxed += 1
            sol = self.solver.solve(self.qp.build(stance, copy=False, relax=relaxed))
        if not sol.ok:
            return ControlOutput(
                self.safe_torques(), "qp_failed", stance, ee_world, projected, True, relaxed
            )
        idx = robot.actuated_v
        if fast is not None and not relaxed:
            tau = fast[1]
        elif _compiled.ENABLED:
            # inverse dynamics + simulated viscous joint damping + arm friction
            # feed-forward (see _arm_friction_feedforward), clipped: one kernel
            tau = np.empty(idx.shape[0])
            _kernels.legged_torques(
                robot.M,
                robot.nle,
                self.qp.last_contact_jacobian,
                sol.x,
                idx,
                robot.frame_jacobian(self.ee.frame_id),
                self._arm_v,
                self.ee.target_velocity,
                self._arm_friction,
                1e-3,
                self._friction_out,
                self._arm_a,
                robot.model.damping,
                v,
                robot.tau_max,
                tau,
            )
            if self._lane and not relaxed:
                self._try_lane(stance)
        else:
            tau = self.qp.torques(sol.x)
            tau = tau + robot.model.damping[idx] * v[idx]  # simulated viscous joint damping
            tau = tau + self._arm_friction_feedforward()
            tau = np.clip(tau, -robot.tau_max[idx], robot.tau_max[idx])
        return ControlOutput(
            tau, "ok", stance, ee_world, projected, sol.cold_retry or relaxed > 0, relaxed
        )

    def _set_gripper(self) -> None:
        """Write the gripper's open or closed joint targets into the posture target."""
        grip = self._grip
        if grip is not None:
            self.posture.target[grip[0]] = grip[1][self.gripper_closed]

    def _try_lane(self, stance: tuple[str, ...]) -> None:
        """Make ``stance``'s one-kernel lane (:class:`LeggedLane`) when a try is due."""
        if self._lane_wait.due(stance):
            lane = LeggedLane.make(self, stance)
            if lane is not None:
                self._lanes[stance] = lane
            self._lane_wait.tried(stance, lane is not None)

    def _arm_friction_feedforward(self) -> np.ndarray:
        """``friction * tanh(v_ref / 0.02)`` on the arm joints (na,).

        ``v_ref`` is the arm joint velocity that realizes the EE reference's velocity
        (damped pseudo-inverse of the arm columns of the EE Jacobian): built from the
        reference, not the measurement, so it does not chatter. It lets the arm break
        away from its simulated dry friction (1-2 N m on the Z1) when the target moves.
        The reference path's; the compiled tick computes it in ``_kernels.legged_torques``.
        """
        robot = self.robot
        cols = self._arm_v
        out = np.zeros(robot.na)
        if not np.any(self.ee.target_velocity):
            return out
        J = robot.frame_jacobian(self.ee.frame_id)[:, cols]
        v_ref = J.T @ np.linalg.solve(J @ J.T + 1e-3 * np.eye(6), self.ee.target_velocity)
        out[self._arm_a] = robot.model.friction[cols] * np.tanh(v_ref / 0.02)
        return out

    def safe_torques(self) -> np.ndarray:
        """Joint PD toward the nominal posture plus the nonlinear effects (no QP)."""
        robot = self.robot
        idx = robot.actuated_v
        err = pin.difference(robot.model, robot.q, self.q_nominal)[idx]
        tau = robot.nle[idx] + 150.0 * err - 5.0 * robot.v[idx]
        return np.clip(tau, -robot.tau_max[idx], robot.tau_max[idx])
