"""DifferentialIKQP: whole-body differential inverse kinematics over velocities ``v``.

For kinematic control (a simulator or robot that tracks joint positions): the same task
objects as the inverse-dynamics QP, through their velocity references
``J v = v* + gain e``; stance contacts become equalities ``J_c v = 0`` (feet stay put);
joint position limits (over one step ``dt``) and velocity limits become box bounds;
extra velocity-level constraints (objects with ``rows(robot) -> (C, lo, hi)``) become
inequality rows ``lo <= C v <= hi``. Integrate the solution with
``pinocchio.integrate(model, q, v * dt)``.

The QP is small and strictly convex (a Tikhonov term), so a cold dense active-set solve
(:class:`~wbc_qp.solvers.DaqpSolver`) is exact and cheap.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.point_contact import PointContact
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.model import RobotModel
from wbc_qp.tasks.task import Task


class _Workspace:
    """Buffers of one QP structure, allocated once and refilled in place every build.

    One per (active contacts, enabled tasks, extra inequality row counts); everything
    constant for the structure (``b = 0``) is written here.
    """

    def __init__(
        self,
        robot: RobotModel,
        contacts: tuple[PointContact, ...],
        tasks: tuple[Task, ...],
        n_in: int,
    ) -> None:
        nv, nc = robot.nv, len(contacts)
        self.task_rows = []
        m = 0
        for t in tasks:
            self.task_rows.append(slice(m, m + t.dim))
            m += t.dim
        self.J, self.WJ = np.zeros((m, nv)), np.zeros((m, nv))
        self.ref, self.w = np.zeros(m), np.zeros(m)
        H = np.zeros((nv, nv))
        self.arrays = (
            H,
            np.zeros(nv),
            np.zeros((3 * nc, nv)),
            np.zeros(3 * nc),
            np.zeros((n_in, nv)),
            np.zeros(n_in),
            np.zeros(n_in),
            np.zeros(nv),
            np.zeros(nv),
        )
        #: the diagonal of H (a writable view: H is contiguous)
        self.H_diag = H.reshape(-1)[:: nv + 1]
        #: the contacts' frame ids, in the rows' order
        self.contact_ids = tuple(c.frame_id for c in contacts)
        self.key = ("ik",) + tuple(c.name for c in contacts)
        self.problem = QPProblem(*self.arrays, key=self.key)


class DifferentialIKQP:
    """Builds the differential-IK QP at the robot's current configuration.

    Args:
        robot: the robot model; call ``robot.update(q, v)`` before :meth:`build`. Its
            position and velocity limits are read here, once.
        tasks: motion tasks (their ``ik_gain`` scales the error feedback); the attribute
            ``tasks`` may be reassigned between builds.
        contacts: contacts the robot may hold fixed; :meth:`build` takes the active ones.
        dt: integration step in [s] (> 0) for the position-limit bounds.
        damping: Tikhonov weight on ``v`` (> 0 keeps the problem strictly convex).
        limit_gain: fraction in (0, 1] of the distance to a position limit that one step
            may cover.
        inequalities: extra constraints on the velocities, objects with
            ``rows(robot) -> (C, lo, hi)`` (``C`` of shape ``(k, nv)``; infinite bounds
            allowed), stacked in this order as the QP's inequality rows.
    """

    def __init__(
        self,
        robot: RobotModel,
        tasks: Sequence[Task],
        contacts: Sequence[PointContact] = (),
        dt: float = 0.01,
        damping: float = 1e-6,
        limit_gain: float = 0.5,
        inequalities: Sequence = (),
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"dt must be finite and > 0; got {dt}")
        if not (0 < limit_gain <= 1):
            raise ConfigurationError(f"limit_gain must be in (0, 1]; got {limit_gain}")
        for con in inequalities:
            if not callable(getattr(con, "rows", None)):
                raise ConfigurationError(
                    f"inequalities must have a rows(robot) method; got {type(con).__name__}"
                )
        self.robot = robot
        self.tasks = list(tasks)
        self.contacts = {c.name: c for c in contacts}
        self.dt = float(dt)
        self.damping = float(damping)
        self.limit_gain = float(limit_gain)
        self.inequalities = list(inequalities)
        # limits over the velocity coordinates: +-v_max (free base), and the position
        # limits of the 1-dof joints that have both
        vmax = robot.v_max.copy()
        vmax[: robot.n_base] = np.inf
        self._vmax, self._vmin = vmax, -vmax
        sv, sq = robot._scalar_v, robot._scalar_q
        limited = np.isfinite(robot.q_lower[sv]) & np.isfinite(robot.q_upper[sv])
        self._limit_v, self._limit_q = sv[limited], sq[limited]
        self._limit_lo = robot.q_lower[self._limit_v]
        self._limit_hi = robot.q_upper[self._limit_v]
        self._limit_vmax = vmax[self._limit_v]
        self._contact_sets: dict[tuple[str, ...] | None, tuple[PointContact, ...]] = {}
        self._workspaces: dict[tuple, _Workspace] = {}

    def _active(self, active: Sequence[str] | None) -> tuple[PointContact, ...]:
        key = None if active is None else tuple(active)
        contacts = self._contact_sets.get(key)
        if contacts is not None:
            return contacts
        if key is None:
            contacts = tuple(self.contacts.values())
        else:
            unknown = [a for a in key if a not in self.contacts]
            if unknown:
                raise ConfigurationError(f"active names unknown contacts {unknown}")
            contacts = tuple(self.contacts[a] for a in key)
        self._contact_sets[key] = contacts
        return contacts

    def build(self, active: Sequence[str] | None = None, copy: bool = True) -> QPProblem:
        """Return the QP over ``v`` with contacts ``active`` held (all if None).

        The matrices are filled in place into buffers kept per structure (active
        contacts, enabled tasks, extra inequality rows), so a build allocates next to
        nothing.

        Args:
            active: names of the contacts held fixed (all if None).
            copy: return arrays of the problem's own (True). False returns the
                formulation's buffers themselves (faster, for a caller that solves at
                once): the next build with the same structure overwrites them.
        """
        robot = self.robot
        contacts = self._active(active)
        tasks = tuple(t for t in self.tasks if t.enabled)
        extra = [con.rows(robot) for con in self.inequalities]
        ws_key = (contacts, tasks, tuple(e[0].shape[0] for e in extra))
        ws = self._workspaces.get(ws_key)
        if ws is None:
            n_in = sum(e[0].shape[0] for e in extra)
            ws = self._workspaces[ws_key] = _Workspace(robot, contacts, tasks, n_in)
        H, g, A, _, C, lo, hi, lb, ub = ws.arrays
        # objective: sum of |W^(1/2) (J v - ref)|^2 over the tasks, plus damping |v|^2
        if tasks:
            J, ref, w = ws.J, ws.ref, ws.w
            for t, s in zip(tasks, ws.task_rows, strict=True):
                t.fill_velocity_reference(robot, J, ref, s.start)
                w[s] = t.weight
            if _compiled.ENABLED:
                _kernels.objective(J, ref, w, self.damping, H, g)
            else:
                WJ = np.multiply(w[:, None], J, out=ws.WJ)
                np.matmul(J.T, WJ, out=H)
                np.matmul(WJ.T, ref, out=g)
                np.negative(g, out=g)
                ws.H_diag += self.damping
        else:
            H.fill(0.0)
            g.fill(0.0)
            ws.H_diag[:] = self.damping
        # equalities: the held contacts' linear velocities are zero (b = 0)
        for i, fid in enumerate(ws.contact_ids):
            A[3 * i : 3 * i + 3] = robot.frame_jacobian(fid)[:3]
        # inequalities: the extra rows
        r = 0
        for C_e, lo_e, hi_e in extra:
            k = C_e.shape[0]
            C[r : r + k] = C_e
            lo[r : r + k] = lo_e
            hi[r : r + k] = hi_e
            r += k
        # box: velocity limits, and position limits reached at limit_gain per step
        # (never tighter than zero: a joint past its limit may stay, not run on)
        gain, dt = self.limit_gain, self.dt
        if _compiled.ENABLED:
            _kernels.ik_bounds(
                robot.q,
                self._vmax,
                self._limit_v,
                self._limit_q,
                self._limit_lo,
                self._limit_hi,
                gain,
                dt,
                lb,
                ub,
            )
        else:
            q = robot.q[self._limit_q]
            lb[:] = self._vmin
            ub[:] = self._vmax
            low = np.minimum(gain * (self._limit_lo - q) / dt, 0.0)
            high = np.maximum(gain * (self._limit_hi - q) / dt, 0.0)
            lb[self._limit_v] = np.maximum(low, -self._limit_vmax)
            ub[self._limit_v] = np.minimum(high, self._limit_vmax)
        if copy:
            return QPProblem(*(x.copy() for x in ws.arrays), key=ws.key)
        return ws.problem
