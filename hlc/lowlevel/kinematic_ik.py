"""The kinematic low level's whole-body differential IK (one QP per IK update).

:class:`KinematicIK` holds the B1 + Z1 kinematics model, the tasks and a
:class:`wbc_qp.DifferentialIKQP` over them, solved by a library solver
(:class:`wbc_qp.solvers.DaqpSolver` by default). Base rows are in the heading frame
``[fwd, lat, z, roll, pitch, yaw]``:

- the end-effector pose (``gripperStator``) at the command frame's EE target, with its
  velocity under the command fed forward;
- the base's planar pose at the command frame (its velocity fed forward), roll level,
  height at nominal above the terrain and pitch 0 with low weights, so the legs squat and
  the base pitches to extend the arm's reach (:meth:`KinematicIK.set_mode` locks them);
- a posture task toward the reset pose (low weight; the gripper joint is held);
- feet: stance contacts (``J_c v = 0``) while standing; while walking, position tasks to
  the stand footprint under the command frame on the terrain surface (they glide);
- :class:`BaseBand`: hard bounds on the base's height above the terrain and its pitch,
  as the QP's inequality rows.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hlc.lowlevel.command_frame import CommandFrame, rz
from hlc.lowlevel.kinematic_config import KinematicConfig
from robots.b1z1 import constants as c
from robots.b1z1.model import load_pinocchio, stand_configuration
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
from wbc_qp.solvers import DaqpSolver

#: the IK QP's solvers by :attr:`KinematicConfig.ik_solver` name
SOLVERS = {"daqp": DaqpSolver, "proxqp": ProxQPSolver}


class BaseBand:
    """Velocity rows bounding the base's height above the ground and its pitch.

    An inequality of :class:`wbc_qp.DifferentialIKQP` (``rows(robot)``): the base's
    local z and pitch-rate velocities (free-flyer coordinates 2 and 4) are bounded so that
    one IK period ``dt`` keeps the height above :attr:`ground` in ``height_bounds`` and the
    pitch within ``+-pitch_limit`` (small-tilt approximation); outside the band they head
    straight back into it. The EE task may squat and pitch the body only that far; beyond,
    the arm must do the rest.

    Args:
        nv: the model's velocity dimension.
        height_bounds: ``(low, high)`` in [m] above the ground.
        pitch_limit: in [rad].
        dt: the IK period in [s].
    """

    def __init__(
        self, nv: int, height_bounds: tuple[float, float], pitch_limit: float, dt: float
    ) -> None:
        self.height_bounds = (float(height_bounds[0]), float(height_bounds[1]))
        self.pitch_limit = float(pitch_limit)
        self.dt = float(dt)
        #: terrain height in [m] under the base (set before each build)
        self.ground = 0.0
        self._C = np.zeros((2, nv))
        self._C[0, 2] = self._C[1, 4] = 1.0
        self._lo, self._hi = np.zeros(2), np.zeros(2)

    def rows(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(C, lo, hi)`` at the robot's configuration (buffers, refilled)."""
        q, dt = robot.q, self.dt
        lo, hi = self.height_bounds
        z = q[2] - self.ground
        # pitch of Rz Ry Rx: asin(-R[2, 0]), R[2, 0] of the (x, y, z, w) quaternion as
        # Eigen's toRotationMatrix forms it (in floats: ~25 us cheaper per update)
        qx, qy, qz, qw = q[3:7].tolist()
        r20 = qx * (2.0 * qz) - qw * (2.0 * qy)
        pitch = float(np.arcsin(min(max(-r20, -1.0), 1.0)))  # numpy's asin, as ypr
        p = self.pitch_limit
        self._lo[0], self._hi[0] = (lo - z) / dt, (hi - z) / dt
        self._lo[1], self._hi[1] = (-p - pitch) / dt, (p - pitch) / dt
        return self._C, self._lo, self._hi


class KinematicIK:
    """The tasks and differential-IK QP of :class:`~hlc.lowlevel.kinematic.KinematicLowLevel`.

    Args:
        cfg: the backend's settings (weights, gains, bounds, ``ik_dt``, ``ik_solver``).
    """

    def __init__(self, cfg: KinematicConfig) -> None:
        self.cfg = cfg
        gain = cfg.ik_correction / cfg.ik_dt
        pin_model = load_pinocchio()
        robot = RobotModel(pin_model, actuated_joints=c.ACTUATED_JOINTS)
        self.robot = robot
        self.q_stand = stand_configuration(pin_model)
        robot.update_kinematics(self.q_stand)
        self.ee = FrameTask(
            robot, c.GRIPPER_STATOR_FRAME, cfg.ee_weight[:3], cfg.ee_weight[3:], ik_gain=gain
        )
        self.base = BaseTask(robot, c.BASE_FRAME, cfg.base_weight, ik_gain=gain)
        self.feet = [FramePositionTask(robot, f, 0.0, ik_gain=gain) for f in c.FOOT_FRAMES]
        w = np.full(robot.nv - 6, cfg.posture_weight)
        self.grip_v = pin_model.joints[pin_model.getJointId(c.GRIPPER_JOINT)].idx_v
        w[self.grip_v - 6] = 100.0
        self.posture = PostureTask(robot, w, ik_gain=cfg.posture_gain)
        self.posture.set_target(self.q_stand)
        contacts = [PointContact(robot, f) for f in c.FOOT_FRAMES]
        self._tasks_stand = [self.ee, self.base, self.posture]
        self._tasks_walk = [*self._tasks_stand, *self.feet]
        self.band = BaseBand(robot.nv, cfg.height_bounds, cfg.pitch_limit, cfg.ik_dt)
        self.qp = DifferentialIKQP(
            robot, list(self._tasks_stand), contacts, dt=cfg.ik_dt, inequalities=[self.band]
        )
        self.solver = SOLVERS[cfg.ik_solver]()
        self.walking = False
        #: the last QP built (the QP's own buffers: the next build overwrites them)
        self.problem: QPProblem | None = None
        # Stand footprint: feet relative to the base, heading frame (x, y).
        base0 = robot.frame_placement(robot.frame_id(c.BASE_FRAME)).translation
        self.footprint = np.array(
            [
                robot.frame_placement(robot.frame_id(f)).translation[:2] - base0[:2]
                for f in c.FOOT_FRAMES
            ]
        )
        #: the shoulder (``link01``) at the stand pose, heading frame, at ``base_height``
        self.shoulder = robot.frame_placement(robot.frame_id("link01")).translation.copy()
        self.shoulder[2] -= base0[2] - cfg.base_height
        self.shoulder[:2] -= base0[:2]
        self._v0 = np.zeros(robot.nv)
        self._v_world = np.zeros(6)
        self._eye3 = np.eye(3)

    def set_mode(self, non_full_body: bool) -> None:
        """Lock (True: ``locked_weight``) or free the base height and pitch rows."""
        w = np.array(self.cfg.base_weight, dtype=float)
        if non_full_body:
            w[2] = w[4] = self.cfg.locked_weight
        self.base.set_weight(w)

    def reset(self, q: np.ndarray) -> None:
        """Stand at configuration ``q``: posture target ``q``, feet in stance."""
        self.posture.set_target(q)
        self.robot.update_kinematics(q, self._v0)
        self.set_walking(False)

    def set_walking(self, walking: bool) -> None:
        """Switch the feet between stance contacts and gliding position tasks."""
        weight = self.cfg.foot_weight if walking else 0.0
        for task in self.feet:
            task.set_weight(weight)
        self.qp.tasks = self._tasks_walk if walking else self._tasks_stand
        self.walking = walking

    def solve(
        self,
        q: np.ndarray,
        frame: CommandFrame,
        v_x: float,
        yaw_rate: float,
        rel: np.ndarray,
        feet_z: np.ndarray,
        walking: bool,
    ) -> np.ndarray | None:
        """Return the whole-body velocity (nv,) of one IK update from ``q``, or None.

        Targets are the command frame's at the interval's start with their velocity under
        ``(v_x, yaw_rate)`` fed forward (the IK state then tracks a moving target without
        lag or lead); ``rel`` (4, 2) is the stand footprint turned to the frame's heading
        (feet relative to the frame's origin), ``feet_z`` (4,) the terrain under it. None
        when the solver fails.
        """
        cfg, robot = self.cfg, self.robot
        robot.update_kinematics(q, self._v0)
        w = yaw_rate
        heading = frame.heading()  # rz(frame.yaw)
        cy, sy = heading[0, 0], heading[1, 0]  # its cos and sin of the yaw
        v_world = self._v_world
        v_world[0], v_world[1], v_world[5] = v_x * cy, v_x * sy, w
        # base: planar pose of the command frame, height over the terrain under the feet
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
        if walking != self.walking:
            self.set_walking(walking)
        if walking:
            feet_xy = frame.xy + rel
            for i, task in enumerate(self.feet):
                task.target = pin.SE3(
                    self._eye3, np.array([feet_xy[i, 0], feet_xy[i, 1], feet_z[i] + c.FOOT_RADIUS])
                )
                fv = task.target_velocity
                fv[0] = v_world[0] - w * rel[i, 1]
                fv[1] = v_world[1] + w * rel[i, 0]
                fv[2] = 0.0
        self.band.ground = ground
        self.problem = self.qp.build(() if walking else None, copy=False)
        sol = self.solver.solve(self.problem)
        if not sol.ok:
            return None
        v = sol.x.copy()  # a solver may keep its answer (a warm start)
        v[self.grip_v] = 0.0
        return v
