"""InverseDynamicsQP: weighted whole-body inverse dynamics over ``x = [a, f]``.

Torques are eliminated from the QP (the actuated rows of the equations of motion give
them back afterwards, ``tau = M_a a + h_a - J_ca^T f``), so the QP has ``nv + 3 nc``
variables: joint accelerations and the world-axes forces of the active contacts.

- objective: the motion tasks' ``|J a - ref|^2_W``, the contact-force regularization,
  and a small Tikhonov term;
- equalities: the 6 floating-base rows, zero acceleration of every active contact;
- inequalities: friction pyramids and normal-force bounds, torque limits;
- box: joint position/velocity limits as acceleration bounds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wbc_qp.constraints.floating_base_dynamics import FloatingBaseDynamics, TorqueLimits
from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.constraints.point_contact import PointContact
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.model import RobotModel
from wbc_qp.tasks.contact_force_task import ContactForceTask
from wbc_qp.tasks.task import Task


@dataclass
class InverseDynamicsResult:
    """Decoded QP solution.

    Attributes:
        a: joint accelerations (nv,).
        forces: world-axes force (3,) in [N] per active contact name.
        tau: actuated joint torques (na,) in [N m], order of ``robot.actuated_joints``.
    """

    a: np.ndarray
    forces: dict[str, np.ndarray]
    tau: np.ndarray


class InverseDynamicsQP:
    """Builds the inverse-dynamics QP from tasks and contacts at the robot's state.

    Args:
        robot: the robot model; call ``robot.update(q, v)`` before :meth:`build`.
        tasks: motion tasks.
        contacts: every contact the robot may use; :meth:`build` takes the active ones.
        force_task: contact-force regularization (None: none).
        joint_limits: joint-limit acceleration bounds (None: none).
        torque_limits: add the torque-limit rows.
        regularization: Tikhonov weight on all variables (> 0 keeps H positive definite).
        inequalities: extra constraints on the accelerations, objects with
            ``rows(robot) -> (C_a, lo, hi)`` such as :class:`BaseBounds`.
    """

    def __init__(
        self,
        robot: RobotModel,
        tasks: Sequence[Task],
        contacts: Sequence[PointContact] = (),
        force_task: ContactForceTask | None = None,
        joint_limits: JointLimits | None = None,
        torque_limits: bool = True,
        regularization: float = 1e-6,
        inequalities: Sequence = (),
    ) -> None:
        if not robot.floating_base and contacts:
            raise ConfigurationError("contacts need a floating-base robot")
        names = [c.name for c in contacts]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"contact names must be unique; got {names}")
        self.robot = robot
        self.tasks = list(tasks)
        self.contacts = {c.name: c for c in contacts}
        self.force_task = force_task
        self.joint_limits = joint_limits
        self.torque_limits = TorqueLimits() if torque_limits else None
        self.dynamics = FloatingBaseDynamics()
        self.regularization = float(regularization)
        self.inequalities = list(inequalities)

    def _active(self, active: Sequence[str] | None) -> list[PointContact]:
        if active is None:
            return list(self.contacts.values())
        unknown = [a for a in active if a not in self.contacts]
        if unknown:
            raise ConfigurationError(
                f"active names unknown contacts {unknown}; known: {list(self.contacts)}"
            )
        return [self.contacts[a] for a in active]

    def build(self, active: Sequence[str] | None = None) -> QPProblem:
        """Return the QP at the robot's current state with contacts ``active`` (all if None)."""
        robot = self.robot
        nv, contacts = robot.nv, self._active(active)
        nc = len(contacts)
        n = nv + 3 * nc
        # objective
        H = np.zeros((n, n))
        g = np.zeros(n)
        rows = [t.acceleration_reference(robot) + (t.weight,) for t in self.tasks if t.enabled]
        if rows:
            J = np.vstack([r[0] for r in rows])
            ref = np.concatenate([r[1] for r in rows])
            w = np.concatenate([r[2] for r in rows])
            WJ = w[:, None] * J
            H[:nv, :nv] = J.T @ WJ
            g[:nv] = -WJ.T @ ref
        H[np.diag_indices(n)] += self.regularization
        if self.force_task is not None and self.force_task.enabled and nc:
            wf = self.force_task.weight
            for i, c in enumerate(contacts):
                s = slice(nv + 3 * i, nv + 3 * i + 3)
                H[s, s] += wf * np.eye(3)
                g[s] -= wf * self.force_task.reference(c.name, nc)
        # contact Jacobians
        Jc = np.zeros((3 * nc, nv))
        rhs_c = np.zeros(3 * nc)
        for i, c in enumerate(contacts):
            Jc[3 * i : 3 * i + 3], rhs_c[3 * i : 3 * i + 3] = c.acceleration_rows(robot)
        # equalities: base dynamics, contact accelerations
        nb = robot.n_base
        A = np.zeros((nb + 3 * nc, n))
        b = np.zeros(nb + 3 * nc)
        self.dynamics.rows(robot, Jc, A[:nb], b[:nb])
        A[nb:, :nv] = Jc
        b[nb:] = rhs_c
        # inequalities: friction, torque limits
        n_tau = robot.na if self.torque_limits is not None else 0
        extra = [c.rows(robot) for c in self.inequalities]
        n_extra = sum(e[0].shape[0] for e in extra)
        n_in = 5 * nc + n_tau + n_extra
        C = np.zeros((n_in, n))
        lo = np.zeros(n_in)
        hi = np.zeros(n_in)
        r0 = 5 * nc + n_tau
        for C_a, lo_e, hi_e in extra:
            k = C_a.shape[0]
            C[r0 : r0 + k, :nv] = C_a
            lo[r0 : r0 + k], hi[r0 : r0 + k] = lo_e, hi_e
            r0 += k
        for i, c in enumerate(contacts):
            r = slice(5 * i, 5 * i + 5)
            C[r, nv + 3 * i : nv + 3 * i + 3] = c.friction_matrix
            lo[r], hi[r] = c.force_bounds()
        if self.torque_limits is not None:
            r = slice(5 * nc, 5 * nc + n_tau)
            self.torque_limits.rows(robot, Jc, C[r], lo[r], hi[r])
        # box: joint limits on accelerations
        lb = np.full(n, -np.inf)
        ub = np.full(n, np.inf)
        if self.joint_limits is not None:
            lb[:nv], ub[:nv] = self.joint_limits.bounds(robot)
        self._last = (contacts, Jc)
        return QPProblem(H, g, A, b, C, lo, hi, lb, ub, key=tuple(c.name for c in contacts))

    def recover(self, x: np.ndarray) -> InverseDynamicsResult:
        """Decode the solution ``x`` of the last built QP into ``(a, forces, tau)``."""
        robot = self.robot
        contacts, Jc = self._last
        nv = robot.nv
        a = x[:nv]
        f = x[nv:]
        idx = robot.actuated_v
        tau = robot.M[idx] @ a + robot.nle[idx] - Jc[:, idx].T @ f
        forces = {c.name: f[3 * i : 3 * i + 3].copy() for i, c in enumerate(contacts)}
        return InverseDynamicsResult(a.copy(), forces, tau)
