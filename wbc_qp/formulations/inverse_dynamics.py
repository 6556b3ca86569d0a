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
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.base_bounds import BaseBounds
from wbc_qp.constraints.floating_base_dynamics import FloatingBaseDynamics, TorqueLimits
from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.constraints.point_contact import PointContact
from wbc_qp.constraints.support_polygon import SupportPolygon
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.model import RobotModel
from wbc_qp.tasks.base_task import BaseTask
from wbc_qp.tasks.contact_force_task import ContactForceTask
from wbc_qp.tasks.frame_task import FrameOrientationTask, FramePositionTask, FrameTask
from wbc_qp.tasks.posture_task import PostureTask
from wbc_qp.tasks.task import Task

#: task kinds of the fused kernel (``_kernels.id_assemble``); a task of any other class
#: (a user's, or a subclass) fills its own rows first (kind 0)
_FRAME_KINDS = (FrameTask, FramePositionTask, FrameOrientationTask)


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


class _Workspace:
    """Buffers of one QP structure, allocated once and refilled in place every tick.

    Everything constant for the structure (zeros, infinite bounds, the pyramid's
    lower bounds and upper zeros) is written here; :meth:`InverseDynamicsQP.build`
    only writes what changes.
    """

    def __init__(
        self,
        form: InverseDynamicsQP,
        contacts: tuple[PointContact, ...],
        tasks: tuple[Task, ...],
        extra: Sequence[int],
    ) -> None:
        robot = form.robot
        nv, nc = robot.nv, len(contacts)
        n = nv + 3 * nc
        self.n_tau = robot.na if form.torque_limits is not None else 0
        n_eq = robot.n_base + 3 * nc
        n_in = 5 * nc + self.n_tau + sum(extra)
        H = np.zeros((n, n))
        lo, hi = np.zeros(n_in), np.zeros(n_in)
        for i in range(nc):
            lo[5 * i : 5 * i + 4] = -np.inf
        A = np.zeros((n_eq, n))
        self.arrays = (
            H,
            np.zeros(n),
            A,
            np.zeros(n_eq),
            np.zeros((n_in, n)),
            lo,
            hi,
            np.full(n, -np.inf),
            np.full(n, np.inf),
        )
        #: the diagonal of H (a writable view)
        self.H_diag = H.reshape(-1)[:: n + 1]
        #: the stacked contact Jacobians: a view into A's contact rows
        self.Jc = A[robot.n_base :, :nv]
        self.friction: list[np.ndarray | None] = [None] * nc
        self.task_rows = []
        m = 0
        for t in tasks:
            self.task_rows.append(slice(m, m + t.dim))
            m += t.dim
        self.J, self.WJ = np.zeros((m, nv)), np.zeros((m, nv))
        self.ref, self.w = np.zeros(m), np.zeros(m)
        self.JtWJ, self.g_a = np.zeros((nv, nv)), np.zeros(nv)
        self.key = tuple(c.name for c in contacts)
        self.problem = QPProblem(*self.arrays, key=self.key)
        #: the fused kernel's tables for this structure (None until the first build
        #: that can use it)
        self.fused: _Fused | None = None
        self.fused_tried = False


class _Fused:
    """The tables of ``_kernels.id_assemble`` for one QP structure.

    Per tick :meth:`gather` copies each task's weight, gains, feed-forwards and target
    into one parameter array (one ``np.concatenate``); everything else the kernel reads
    from the robot's arrays and the workspace. The arguments that stay the same objects
    go to the kernel as one table of addresses (``_kernels.pack``): numba's check of ~46
    arguments per call cost ~15 us a tick.
    """

    #: pass the unchanging arguments packed (False: one by one, e.g. to compare the two)
    packed = True

    def __init__(self, form: InverseDynamicsQP, ws: _Workspace, tasks, contacts) -> None:
        robot = form.robot
        rows, kinds, off = [], [], 0
        self.generic: list[tuple[Task, int]] = []
        self.base: BaseTask | None = None
        self.posture: PostureTask | None = None
        for t, s in zip(tasks, ws.task_rows, strict=True):
            if type(t) in _FRAME_KINDS:
                kind, extra, fid, r0 = 1, 12, t.frame_id, t.rows.start
            elif type(t) is BaseTask and self.base is None:
                kind, extra, fid, r0 = 2, 18, t.frame_id, 0
                self.base = t
            elif type(t) is PostureTask and self.posture is None:
                kind, extra, fid, r0 = 3, 0, 0, 0
                self.posture = t
            else:
                kind, extra, fid, r0 = 0, 0, 0, 0
                self.generic.append((t, s.start))
            rows.append((kind, fid, r0, s.start, t.dim, off))
            kinds.append(kind)
            off += 5 * t.dim + extra
        self.plan = np.array(rows, dtype=np.int64).reshape(len(rows), 6)
        self.kinds = tuple(kinds)
        self.tasks = tuple(tasks)
        self.params = np.zeros(off)
        #: the packed table of the arrays :meth:`gather` copies
        self._gather_table = _kernels.PackedTable()
        #: frames whose batched Jacobian and drift the kernel reads
        self.fids = np.array(
            [r[1] for r in rows if r[0] in (1, 2)] + [c.frame_id for c in contacts],
            dtype=np.int64,
        )
        # the extra inequalities the kernel fills itself (the first of each class)
        self.bb: BaseBounds | None = None
        self.sp: SupportPolygon | None = None
        for con in form.inequalities:
            if type(con) is BaseBounds and self.bb is None:
                self.bb = con
            elif type(con) is SupportPolygon and self.sp is None:
                self.sp = con
        if self.bb is not None:
            self.fids = np.r_[self.fids, self.bb.frame_id].astype(np.int64)
        self.no_ids = np.zeros(0, dtype=np.int64)
        self.no_2d = np.zeros((0, robot.nv))
        self.no_pts = np.zeros((0, 2))
        self.pts: dict[int, np.ndarray] = {}
        #: the robot's batch epoch the frame rows were checked for
        self.epoch: tuple | None = None
        #: the kernel's unchanging arguments (:meth:`bind`; None: to bind at that epoch)
        self.static: tuple | None = None
        #: :attr:`static` packed for ``id_assemble_packed`` (None: not packable)
        self.table: np.ndarray | None = None
        self.bb_row = self.sp_row = -1
        self.base_vt = np.zeros(6)
        self.post_err = np.zeros(robot.nv - robot.n_base)
        #: every joint dof a 1-dof joint's: the kernel computes the posture error itself
        self.scalar_posture = robot._scalar_v.size == robot.nv - robot.n_base
        self.sv = robot._scalar_v.astype(np.int64)
        self.sq = robot._scalar_q.astype(np.int64)
        self.no_q = np.zeros(0)
        self.cfid = np.array([c.frame_id for c in contacts], dtype=np.int64)
        self.cpar = np.array([[c.kd, c.fmin, c.fmax, 1.0] for c in contacts]).reshape(-1, 4)
        self.contacts = contacts
        jl = form.joint_limits
        nv = robot.nv
        #: the joint-limit box: vmax, q_lo, q_hi (nv each), horizon, dt, on
        self.jl = np.zeros(3 * nv + 3)
        if jl is not None:
            self.jl[:nv], self.jl[nv : 2 * nv], self.jl[2 * nv : 3 * nv] = jl._vmax, jl._lo, jl._hi
            self.iv = jl._limited_v.astype(np.int64)
            self.iq = jl._limited_q.astype(np.int64)
        else:
            self.iv = self.iq = np.zeros(0, dtype=np.int64)

    def ready(self, robot: RobotModel) -> tuple | None:
        """Return the robot's batches if every frame the kernel reads is in them, else None."""
        batches = robot._frame_batches()
        if batches is None:
            robot._want_batches()  # a robot with one or two frames batches from now on
            return None
        if batches[4] != self.epoch:
            if self.fids.size and (
                batches[1][self.fids].min() < 0 or batches[3][self.fids].min() < 0
            ):
                return None
            self.epoch = batches[4]
            self.static = None  # the batch arrays are new: rebind
        return batches

    def bind(self, robot: RobotModel, ws: _Workspace, extra: list, batches: tuple) -> tuple:
        """Return the kernel's arguments that stay the same objects (see ``id_assemble``).

        Pinocchio's matrices are views of storage it keeps (written in place by every
        update); the robot's batches change only with their epoch, which rebinds.
        """
        bb, sp = self.bb, self.sp
        self.bb_row = self.sp_row = -1
        r0 = 5 * len(self.contacts) + ws.n_tau
        for con, k, _ in extra:  # the workspace fixes the rows of every extra inequality
            if con is bb:
                self.bb_row = r0
            elif con is sp and k:
                self.sp_row = r0
            r0 += k
        data = robot.data
        if self.bb_row >= 0:
            bb_part = (self.bb_row, bb.frame_id, bb._fids, bb._masks, bb._P, bb._dz)
        else:
            bb_part = (-1, 0, self.no_ids, self.no_2d, self.no_pts, self.no_q)
        H, g, A, b, C, lo, hi, lb, ub = ws.arrays
        self.static = (
            data.M,
            data.nle,
            robot.frame_poses(),
            *batches[:4],
            self.plan,
            self.params,
            self.post_err,
            self.sv,
            self.sq,
            self.base_vt,
            ws.J,
            ws.ref,
            ws.w,
            H,
            g,
            self.cfid,
            self.cpar,
            robot.n_base,
            robot.actuated_v,
            ws.n_tau,
            A,
            b,
            C,
            lo,
            hi,
            self.jl,
            self.iv,
            self.iq,
            lb,
            ub,
            *bb_part,
            data.J,
            data.dJ,
            self.sp_row,
            data.com[0],
            data.vcom[0],
            data.acom[0],
            data.Jcom,
        )
        # the same arguments as one table of addresses (None: they go one by one)
        self.table = None
        if _Fused.packed:
            self.table = _kernels.pack(_kernels.ID_ASSEMBLE_SPEC, self.static)
        return self.static

    def extra_args(self, robot: RobotModel) -> tuple:
        """Return the kernel's per-tick arguments of BaseBounds and SupportPolygon.

        ``(bb_lo, bb_hi, bb_horizon, sp_feet, sp_points, sp_margin, sp_horizon)``, the
        unused ones empty; with the support polygon, the robot's CoM drift is computed
        (into ``data.acom``, which the kernel reads). The base bounds' rows read
        ``data.dJ``: this tick's, since the drift batch (which :meth:`ready` found filled)
        is computed from it.
        """
        if self.bb_row >= 0:
            bb_lo, bb_hi = self.bb._limits()
            bb_h = self.bb.horizon
        else:
            bb_lo = bb_hi = self.no_q
            bb_h = 1.0
        if self.sp_row >= 0:
            sp = self.sp
            sp_ids = sp._feet_array()
            pts = self.pts.get(sp_ids.shape[0])
            if pts is None:
                pts = self.pts[sp_ids.shape[0]] = np.empty((sp_ids.shape[0], 2))
            robot.com_drift()
            return bb_lo, bb_hi, bb_h, sp_ids, pts, sp.margin, sp.horizon
        return bb_lo, bb_hi, bb_h, self.no_ids, self.no_pts, 0.0, 1.0

    def gather(self) -> None:
        """Copy the tasks' parameters into :attr:`params` (see ``id_assemble``).

        One kernel copies them from a table of their addresses (``_kernels.PackedTable``:
        made again when one is a new array; the usual case is the same arrays, written in
        place); ``np.concatenate`` when they do not pack or are new every tick.
        """
        table, parts = self.gather_table()
        if table is not None:
            _kernels.gather(table, self.params)
        else:
            np.concatenate(parts, out=self.params)

    def gather_table(self) -> tuple[np.ndarray | None, list]:
        """Return :meth:`gather`'s packed table (None: it does not pack) and its arrays."""
        parts = []
        for t, kind in zip(self.tasks, self.kinds, strict=True):
            parts += (t.weight, t.kp, t.kd, t.target_velocity, t.target_acceleration)
            if kind == 1:
                parts += t._target_flat()
            elif kind == 2:
                parts += (*t._target_flat(), t.target_velocity_world)
        return self._gather_table.get(parts), parts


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
        self._contact_sets: dict[tuple[str, ...] | None, tuple[PointContact, ...]] = {}
        #: :meth:`_enabled_tasks`' cache: the task list it is for, the enabled tuple per
        #: weight mask, the weights' packed table
        self._enabled_of: tuple = ()
        self._enabled_sets: dict[int, tuple[Task, ...]] = {}
        self._weights = _kernels.PackedTable()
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
                raise ConfigurationError(
                    f"active names unknown contacts {unknown}; known: {list(self.contacts)}"
                )
            contacts = tuple(self.contacts[a] for a in key)
        self._contact_sets[key] = contacts
        return contacts

    def _enabled_tasks(self) -> tuple[Task, ...]:
        """Return the tasks with a positive weight, in order.

        Compiled: one kernel over the weights' addresses while they are the same arrays
        as last tick (a weight changed in place counts too), instead of each task's
        ``enabled`` (~0.8 us each).
        """
        tasks = tuple(self.tasks)  # a list: a caller may change it
        if not _compiled.ENABLED or not _kernels._PACKABLE or len(tasks) > 62:
            return tuple(t for t in tasks if t.enabled)
        if tasks != self._enabled_of:
            self._enabled_of, self._enabled_sets = tasks, {}
            self._weights = _kernels.PackedTable()
        table = self._weights.get([t.weight for t in tasks])
        if table is None:
            return tuple(t for t in tasks if t.enabled)
        mask = _kernels.positive_mask(table)
        enabled = self._enabled_sets.get(mask)
        if enabled is None:
            enabled = self._enabled_sets[mask] = tuple(
                t for k, t in enumerate(tasks) if mask >> k & 1
            )
        return enabled

    def build(
        self, active: Sequence[str] | None = None, copy: bool = True, relax: int = 0
    ) -> QPProblem:
        """Return the QP at the robot's current state with contacts ``active`` (all if None).

        The matrices are filled in place into buffers kept per structure (active contacts,
        enabled tasks, extra inequality rows), so a tick allocates next to nothing.

        Args:
            active: names of the active contacts (all if None).
            copy: return arrays of the problem's own (True). False returns the
                formulation's buffers themselves (faster, for a controller that solves at
                once): the next :meth:`build` with the same structure overwrites them.
            relax: 0 builds every constraint. 1 leaves out the rows an extra inequality
                names in its ``relaxable_rows`` (index array; e.g. the look-ahead heights
                of :class:`BaseBounds`, not its pitch): they stay, unbounded, so the
                structure and its warm start are kept. 2 also leaves out the joint-limit
                box. A caller whose QP is infeasible re-solves with these state bounds
                relaxed; the physics rows (dynamics, contacts, friction, torque limits)
                always stay.
        """
        robot = self.robot
        nv, nb = robot.nv, robot.n_base
        contacts = self._active(active)
        nc = len(contacts)
        tasks = self._enabled_tasks()
        # extra inequalities: a constraint with fill_rows writes in place; others' rows
        # are computed here (their count is part of the structure)
        extra = []
        for con in self.inequalities:
            if hasattr(con, "fill_rows"):
                extra.append((con, con.num_rows(robot), None))
            else:
                rows = con.rows(robot)
                extra.append((con, rows[0].shape[0], rows))
        ws_key = (contacts, tasks, tuple(e[1] for e in extra))
        ws = self._workspaces.get(ws_key)
        if ws is None:
            ws = _Workspace(self, contacts, tasks, ws_key[2])
            self._workspaces[ws_key] = ws
        H, g, A, b, C, lo, hi, lb, ub = ws.arrays
        compiled = _compiled.ENABLED
        if compiled and self._assemble(ws, tasks, contacts, extra, relax):
            return self._finish(ws, extra, relax, copy)
        # objective: motion tasks
        if tasks:
            J, ref, w = ws.J, ws.ref, ws.w
            for t, s in zip(tasks, ws.task_rows, strict=True):
                t.fill_acceleration_reference(robot, J, ref, s.start)
                w[s] = t.weight
            if compiled:
                _kernels.objective(J, ref, w, self.regularization, H, g)
            else:
                WJ = np.multiply(w[:, None], J, out=ws.WJ)
                np.matmul(J.T, WJ, out=ws.JtWJ)
                H[:nv, :nv] = ws.JtWJ
                np.matmul(WJ.T, ref, out=ws.g_a)
                np.negative(ws.g_a, out=g[:nv])
                ws.H_diag[:nv] += self.regularization
        else:
            ws.H_diag[:nv] = self.regularization
        # objective: contact forces
        force = self.force_task is not None and self.force_task.enabled and nc
        if force:
            wf = self.force_task.weight
            ws.H_diag[nv:] = self.regularization + wf
            ft = self.force_task
            share = ft.total_mass * ft.gravity / max(nc, 1)  # the default reference's z
            for i, c in enumerate(contacts):
                k = nv + 3 * i
                custom = ft.references.get(c.name)
                if custom is None:  # scalar writes: the same numbers, no numpy temporaries
                    g[k] = g[k + 1] = -0.0  # -(wf * 0.0)
                    g[k + 2] = -(wf * share)
                else:
                    g[k : k + 3] = -(wf * custom)
        elif nc:
            ws.H_diag[nv:] = self.regularization
            g[nv:] = 0.0
        # equalities: base dynamics, contact accelerations (J_c is a view into A)
        Jc = ws.Jc
        for i, c in enumerate(contacts):
            c.fill_acceleration_rows(robot, A, b, nb + 3 * i)
        if compiled:
            _kernels.dynamics_rows(
                robot.M,
                robot.nle,
                nb,
                3 * nc,
                robot.actuated_v,
                robot.tau_max,
                A,
                b,
                C,
                lo,
                hi,
                5 * nc,
                ws.n_tau,
            )
        else:
            self.dynamics.rows(robot, Jc, A[:nb], b[:nb])
            if self.torque_limits is not None:
                r = slice(5 * nc, 5 * nc + ws.n_tau)
                self.torque_limits.rows(robot, Jc, C[r], lo[r], hi[r])
        # inequalities: friction, extra rows (torque limits above)
        self._extra_rows(ws, extra, relax, 5 * nc + ws.n_tau)
        self._friction_blocks(ws, contacts)
        for i, c in enumerate(contacts):
            lo[5 * i + 4], hi[5 * i + 4] = c.normal_force_bounds()
        # box: joint limits on accelerations
        if self.joint_limits is not None and relax < 2:
            self.joint_limits.fill_bounds(robot, lb, ub)
        else:
            lb[:nv], ub[:nv] = -np.inf, np.inf
        return self._problem(ws, contacts, copy)

    def _friction_blocks(self, ws: _Workspace, contacts: tuple) -> None:
        """Write each contact's friction pyramid into ``C`` where it changed (set_normal)."""
        C, nv = ws.arrays[4], self.robot.nv
        for i, c in enumerate(contacts):
            if ws.friction[i] is not c.friction_matrix:
                C[5 * i : 5 * i + 5, nv + 3 * i : nv + 3 * i + 3] = c.friction_matrix
                ws.friction[i] = c.friction_matrix

    def _extra_rows(
        self, ws: _Workspace, extra: list, relax: int, r0: int, skip: tuple = ()
    ) -> None:
        """Write the extra inequalities' rows from ``C`` row ``r0`` on (not those in ``skip``).

        With ``relax`` >= 1 each one's ``relaxable_rows`` are left unbounded.
        """
        robot = self.robot
        _, _, _, _, C, lo, hi, _, _ = ws.arrays
        for con, k, rows in extra:
            if con in skip:
                pass
            elif rows is None:
                con.fill_rows(robot, C, lo, hi, r0)
            else:
                C[r0 : r0 + k, : robot.nv], lo[r0 : r0 + k], hi[r0 : r0 + k] = rows
            if relax >= 1:
                relaxable = getattr(con, "relaxable_rows", None)
                if relaxable is not None:
                    lo[r0 + relaxable] = -np.inf
                    hi[r0 + relaxable] = np.inf
            r0 += k

    def _problem(self, ws: _Workspace, contacts: tuple, copy: bool) -> QPProblem:
        """Remember what :meth:`torques` needs; return the workspace's problem (or a copy)."""
        self._last = (contacts, ws.Jc)
        if copy:
            self._last = (contacts, ws.Jc.copy())
            return QPProblem(*(x.copy() for x in ws.arrays), key=ws.key)
        return ws.problem

    def _assemble(
        self, ws: _Workspace, tasks: tuple, contacts: tuple, extra: list, relax: int
    ) -> bool:
        """Fill tasks, objective, contacts, dynamics and box in one kernel; False: cannot.

        The compiled path's fast lane: it needs the robot's batched frame Jacobians and
        drifts (from the second update on) and the default force references; otherwise
        :meth:`build` fills the parts one by one. The numbers are the same.
        """
        fused = ws.fused
        if fused is None:
            if ws.fused_tried:
                return False
            ws.fused_tried = True
            fused = ws.fused = _Fused(self, ws, tasks, contacts)
        ft = self.force_task
        force = ft is not None and ft.enabled and len(contacts) > 0
        if force and ft.references:
            return False
        robot = self.robot
        batches = fused.ready(robot)
        if batches is None:
            return False
        for t, row in fused.generic:
            t.fill_acceleration_reference(robot, ws.J, ws.ref, row)
        post_q = fused.no_q
        if fused.posture is not None:
            post = fused.posture
            if fused.scalar_posture:
                post_q = post.target
            else:
                fused.post_err[:] = pin.difference(robot.model, robot.q, post.target)[
                    robot.n_base :
                ]
        fused.gather()
        cpar, nv = fused.cpar, robot.nv
        for i, c in enumerate(contacts):
            cpar[i] = c.kd, c.fmin, c.fmax, c.force_scale
        self._friction_blocks(ws, contacts)
        jl, limits = fused.jl, self.joint_limits
        if limits is not None and relax < 2:
            jl[3 * nv], jl[3 * nv + 1], jl[3 * nv + 2] = limits.horizon, limits.dt, 1.0
        else:
            jl[3 * nv + 2] = 0.0
        static = fused.static or fused.bind(robot, ws, extra, batches)
        bb_lo, bb_hi, bb_h, sp_ids, pts, sp_margin, sp_h = fused.extra_args(robot)
        table = fused.table
        kernel, head = (
            (_kernels.id_assemble_packed, (table,))
            if table is not None
            else (_kernels.id_assemble, static)
        )
        kernel(
            *head,
            robot.v,
            robot.q,
            post_q,
            robot.tau_max,
            self.regularization,
            ft.weight if force else -1.0,
            ft.total_mass * ft.gravity / len(contacts) if force else 0.0,
            bb_lo,
            bb_hi,
            bb_h,
            sp_ids,
            pts,
            sp_margin,
            sp_h,
        )
        if fused.base is not None:
            vt = fused.base.target_velocity
            if type(vt) is np.ndarray and vt.shape == (6,) and vt.dtype == np.float64:
                vt[:] = fused.base_vt  # in place: gather's table keeps pointing at it
            else:
                fused.base.target_velocity = fused.base_vt.copy()
        return True

    def _lane(self) -> tuple | None:
        """Return the fused kernel's tables for this tick's build if it is a plain one, else None.

        Plain: no contacts, no extra inequalities, every enabled task one the kernel
        fills itself, a posture of 1-dof joints, the robot's frame batches unchanged
        since the kernel's arguments were bound and every table packed: then a caller
        (:class:`~wbc_qp.controllers.ArmController`) may run the build inside a kernel of
        its own (``_kernels.arm_tick``) instead of :meth:`build`, with the same numbers.
        Returns ``(workspace, fused, gather table, posture target)``; it sets what
        :meth:`torques` reads as :meth:`build` does.
        """
        if self.contacts or self.inequalities:
            return None
        ws = self._workspaces.get(((), self._enabled_tasks(), ()))
        fused = None if ws is None else ws.fused
        if (
            fused is None
            or fused.generic
            or not fused.scalar_posture
            or fused.base is not None
            or fused.static is None
            or fused.table is None
            or fused.ready(self.robot) is None
            or fused.static is None  # (ready() found new batches: build rebinds)
        ):
            return None
        table = fused.gather_table()[0]
        if table is None:
            return None
        self._last = ((), ws.Jc)
        post_q = fused.posture.target if fused.posture is not None else fused.no_q
        return ws, fused, table, post_q

    def _finish(self, ws: _Workspace, extra: list, relax: int, copy: bool) -> QPProblem:
        """Fill the other extra inequalities' rows after the fused kernel; return the QP."""
        fused = ws.fused
        bb, sp = fused.bb, fused.sp
        # nothing left to write when the kernel filled every extra row and none is relaxed
        if relax or any(con is not bb and con is not sp for con, _, _ in extra):
            r0 = 5 * len(fused.contacts) + ws.n_tau
            self._extra_rows(ws, extra, relax, r0, skip=(bb, sp))
        return self._problem(ws, fused.contacts, copy)

    @property
    def last_contact_jacobian(self) -> np.ndarray:
        """The stacked Jacobian (3 nc x nv) of the last built QP's contacts (its buffer)."""
        return self._last[1]

    def torques(self, x: np.ndarray) -> np.ndarray:
        """Return only :meth:`recover`'s ``tau`` (na,) for the solution ``x``: no copies."""
        robot = self.robot
        Jc = self._last[1]
        idx = robot.actuated_v
        if _compiled.ENABLED:
            tau = np.empty(idx.shape[0])
            _kernels.id_torques(robot.M, robot.nle, Jc, x, idx, tau)
            return tau
        nv = robot.nv
        return robot.M[idx] @ x[:nv] + robot.nle[idx] - Jc[:, idx].T @ x[nv:]

    def recover(self, x: np.ndarray) -> InverseDynamicsResult:
        """Decode the solution ``x`` of the last built QP into ``(a, forces, tau)``."""
        robot = self.robot
        contacts, Jc = self._last
        nv = robot.nv
        a = x[:nv]
        f = x[nv:]
        idx = robot.actuated_v
        if _compiled.ENABLED:
            tau = np.empty(idx.shape[0])
            _kernels.id_torques(robot.M, robot.nle, Jc, x, idx, tau)
        else:
            tau = robot.M[idx] @ a + robot.nle[idx] - Jc[:, idx].T @ f
        forces = {c.name: f[3 * i : 3 * i + 3].copy() for i, c in enumerate(contacts)}
        return InverseDynamicsResult(a.copy(), forces, tau)
