"""ArmController: torque control of a fixed-base arm's end-effector pose."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.inverse_dynamics import InverseDynamicsQP, InverseDynamicsResult
from wbc_qp.model import RobotModel
from wbc_qp.solvers.proxqp_solver import ProxQPSolver
from wbc_qp.tasks.frame_task import FrameTask
from wbc_qp.tasks.posture_task import PostureTask


class ArmController:
    """Inverse-dynamics QP for a fixed-base manipulator: pose task plus posture.

    Args:
        robot: a fixed-base robot model.
        ee_frame: the end-effector frame.
        q_posture: posture reference (also the null-space pull).
        dt: control period in [s].
        ee_kp, ee_kd: end-effector gains in [1/s^2], [1/s].
        posture_weight: weight of the posture task relative to the pose task (1).
        compensate_damping: add the model's viscous joint damping ``model.damping * v``
            to the torques (the simulator applies it; Pinocchio's dynamics do not).
        ee_ki: integral gain in [1/s^3] on the end-effector error, which removes the
            steady error that unmodelled joint friction leaves (the Z1's URDF friction of
            1-2 N m); keep ``ee_ki < ee_kp * ee_kd`` for stability.
        integral_limit: clamp of the integrated error in [m s] / [rad s] (anti-windup).
        friction_feedforward: add ``model.friction * tanh(v_ref / friction_velocity)``,
            with ``v_ref`` the joint velocity that realizes the target end-effector
            velocity (damped pseudo-inverse). Built from the *reference*, not the
            measured velocity, it cannot chatter or destabilize the loop.
        friction_velocity: smoothing velocity of the friction feed-forward in [rad/s].
    """

    def __init__(
        self,
        robot: RobotModel,
        ee_frame: str,
        q_posture: np.ndarray,
        dt: float = 0.002,
        ee_kp: float = 900.0,
        ee_kd: float = 60.0,
        posture_weight: float = 1e-3,
        compensate_damping: bool = True,
        ee_ki: float = 0.0,
        integral_limit: float = 0.02,
        friction_feedforward: bool = True,
        friction_velocity: float = 0.02,
    ) -> None:
        if robot.floating_base:
            raise ConfigurationError("ArmController needs a fixed-base robot")
        self.robot = robot
        self.ee = FrameTask(robot, ee_frame, 1.0, 0.3, kp=ee_kp, kd=ee_kd)
        self.posture = PostureTask(robot, posture_weight, kp=50.0, kd=10.0)
        self.posture.set_target(q_posture)
        self.qp = InverseDynamicsQP(
            robot, [self.ee, self.posture], joint_limits=JointLimits(robot, dt=dt)
        )
        self.solver = ProxQPSolver()
        self.compensate_damping = compensate_damping
        if not (np.isfinite(ee_ki) and 0 <= ee_ki < ee_kp * ee_kd):
            raise ConfigurationError(f"ee_ki must be in [0, ee_kp * ee_kd); got {ee_ki}")
        self.ee_ki, self.integral_limit, self.dt = float(ee_ki), float(integral_limit), float(dt)
        self.integral = np.zeros(6)
        self.friction_feedforward = friction_feedforward
        self.friction_velocity = float(friction_velocity)
        self._feedforward = np.zeros(6)
        self.last: InverseDynamicsResult | None = None

    def set_target(
        self,
        pose: pin.SE3,
        velocity: np.ndarray | None = None,
        acceleration: np.ndarray | None = None,
    ) -> None:
        """Set the end-effector target pose and its world-axes velocity/acceleration (6,)."""
        self.ee.set_target(pose)
        self.ee.target_velocity = np.zeros(6) if velocity is None else np.asarray(velocity, float)
        self._feedforward = np.zeros(6) if acceleration is None else np.asarray(acceleration, float)

    def compute(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return the actuated torques (na,) in [N m] for state ``(q, v)``.

        On a failed solve returns gravity compensation with joint damping (and keeps
        ``self.last`` at None), never NaN.
        """
        self.robot.update(q, v)
        if self.ee_ki > 0:
            e = self.ee.compute_error(self.robot)
            self.integral = np.clip(
                self.integral + e * self.dt, -self.integral_limit, self.integral_limit
            )
        self.ee.target_acceleration = self._feedforward + self.ee_ki * self.integral
        sol = self.solver.solve(self.qp.build())
        idx = self.robot.actuated_v
        if not sol.ok:
            self.last = None
            tau = (
                pin.computeGeneralizedGravity(self.robot.model, self.robot.data, q)[idx]
                - 2.0 * v[idx]
            )
            return np.clip(tau, -self.robot.tau_max[idx], self.robot.tau_max[idx])
        self.last = self.qp.recover(sol.x)
        tau = self.last.tau
        if self.compensate_damping:
            tau = tau + self.robot.model.damping[idx] * v[idx]
        if self.friction_feedforward:
            J = self.ee.compute_jacobian(self.robot)
            v_ref = J.T @ np.linalg.solve(
                J @ J.T + 1e-4 * np.eye(J.shape[0]), self.ee.target_velocity
            )
            tau = tau + self.robot.model.friction[idx] * np.tanh(
                v_ref[idx] / self.friction_velocity
            )
        return np.clip(tau, -self.robot.tau_max[idx], self.robot.tau_max[idx])
