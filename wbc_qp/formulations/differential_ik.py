"""DifferentialIKQP: whole-body differential inverse kinematics over velocities ``v``.

For kinematic control (a simulator or robot that tracks joint positions): the same task
objects as the inverse-dynamics QP, through their velocity references
``J v = v* + gain e``; stance contacts become equalities ``J_c v = 0`` (feet stay put);
joint position limits (over one step ``dt``) and velocity limits become box bounds.
Integrate the solution with ``pinocchio.integrate(model, q, v * dt)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc_qp.constraints.point_contact import PointContact
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.model import RobotModel
from wbc_qp.tasks.task import Task


class DifferentialIKQP:
    """Builds the differential-IK QP at the robot's current configuration.

    Args:
        robot: the robot model; call ``robot.update(q, v)`` before :meth:`build`.
        tasks: motion tasks (their ``ik_gain`` scales the error feedback).
        contacts: contacts the robot may hold fixed; :meth:`build` takes the active ones.
        dt: integration step in [s] (> 0) for the position-limit bounds.
        damping: Tikhonov weight on ``v`` (> 0 keeps the problem strictly convex).
        limit_gain: fraction in (0, 1] of the distance to a position limit that one step
            may cover.
    """

    def __init__(
        self,
        robot: RobotModel,
        tasks: Sequence[Task],
        contacts: Sequence[PointContact] = (),
        dt: float = 0.01,
        damping: float = 1e-6,
        limit_gain: float = 0.5,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"dt must be finite and > 0; got {dt}")
        if not (0 < limit_gain <= 1):
            raise ConfigurationError(f"limit_gain must be in (0, 1]; got {limit_gain}")
        self.robot = robot
        self.tasks = list(tasks)
        self.contacts = {c.name: c for c in contacts}
        self.dt = float(dt)
        self.damping = float(damping)
        self.limit_gain = float(limit_gain)

    def build(self, active: Sequence[str] | None = None) -> QPProblem:
        """Return the QP over ``v`` with contacts ``active`` held (all if None)."""
        robot = self.robot
        nv = robot.nv
        names = list(self.contacts) if active is None else list(active)
        unknown = [a for a in names if a not in self.contacts]
        if unknown:
            raise ConfigurationError(f"active names unknown contacts {unknown}")
        H = np.zeros((nv, nv))
        g = np.zeros(nv)
        rows = [t.velocity_reference(robot) + (t.weight,) for t in self.tasks if t.enabled]
        if rows:
            J = np.vstack([r[0] for r in rows])
            ref = np.concatenate([r[1] for r in rows])
            w = np.concatenate([r[2] for r in rows])
            WJ = w[:, None] * J
            H[:] = J.T @ WJ
            g[:] = -WJ.T @ ref
        H[np.diag_indices(nv)] += self.damping
        A = np.zeros((3 * len(names), nv))
        for i, name in enumerate(names):
            A[3 * i : 3 * i + 3] = robot.frame_jacobian(self.contacts[name].frame_id)[:3]
        b = np.zeros(3 * len(names))
        q = robot.joint_positions(robot.q)
        with np.errstate(invalid="ignore"):
            lo = self.limit_gain * (robot.q_lower - q) / self.dt
            hi = self.limit_gain * (robot.q_upper - q) / self.dt
        lo = np.where(np.isfinite(lo), np.minimum(lo, 0.0), -np.inf)
        hi = np.where(np.isfinite(hi), np.maximum(hi, 0.0), np.inf)
        vmax = robot.v_max.copy()
        vmax[: robot.n_base] = np.inf
        lb = np.maximum(lo, -vmax)
        ub = np.minimum(hi, vmax)
        return QPProblem(
            H,
            g,
            A,
            b,
            np.zeros((0, nv)),
            np.zeros(0),
            np.zeros(0),
            lb,
            ub,
            key=("ik",) + tuple(names),
        )
