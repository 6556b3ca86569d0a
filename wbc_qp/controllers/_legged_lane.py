"""The walking controller's QP build, solve and torques as one kernel, per stance."""

from __future__ import annotations

import operator
import struct
from itertools import chain
from typing import TYPE_CHECKING

import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.base_bounds import BaseBounds
from wbc_qp.constraints.support_polygon import SupportPolygon
from wbc_qp.controllers._lanes import TaskArrays
from wbc_qp.locomotion import _walk_core as wc
from wbc_qp.solvers.daqp_solver import _INF as _DAQP_INF
from wbc_qp.solvers.daqp_solver import DaqpSolver
from wbc_qp.solvers.solution import QPSolution

_chain = chain.from_iterable
#: a contact's row of the fused build's contact parameters
_CPAR = operator.attrgetter("kd", "fmin", "fmax", "force_scale")

if TYPE_CHECKING:  # pragma: no cover
    from wbc_qp.controllers.legged_manipulator import LeggedManipulatorController


class LeggedLane:
    """One stance's QP build, solve and torques as one kernel (``_kernels.legged_tick``).

    Made after a tick in that stance whose build took the fused kernel with nothing left
    for Python to fill (no generic task, a 1-dof-joint posture, no extra inequality but
    the kernel's own :class:`BaseBounds` and :class:`SupportPolygon`, default force
    references), solved by DAQP's direct call at relaxation 0, with every table packed.
    It keeps those tables and the objects they point to that a caller may replace (the
    solver, the joint limits, the force task, the task list, every task's weight and
    each enabled task's gains and targets, the contacts' friction rows, the extra inequalities); it
    holds while all of these are still the controller's, by identity, the robot's frame
    batches are the ones it was made with and the extra inequalities have the same rows.
    What changes every tick (the contacts' force scales and gains, the bounds' limits,
    the support feet, the force task's weight) is read as the build reads it. Arrays
    changed in place need no check, except the task weights, whose enabled set the
    kernel checks itself. The numbers are those of the separate kernels (a test runs
    both).
    """

    __slots__ = (
        "keys", "task_arrays", "inequalities", "ineq_rows", "epoch", "mask",
        "table", "alive", "contacts", "cpar", "fused", "ws", "stack", "Jc", "n", "na",
        "problem", "solution", "hand", "cpar_pack", "cpar_mem", "last",
    )  # fmt: skip

    @staticmethod
    def sources(ctl: LeggedManipulatorController) -> tuple:
        """Return the controller-level objects the lane depends on (see the class)."""
        qp = ctl.qp
        return (
            ctl.solver,
            qp.joint_limits,
            qp.force_task,
            qp._weights,
            ctl.ee.target_velocity,
        )

    @classmethod
    def make(cls, ctl: LeggedManipulatorController, stance: tuple) -> LeggedLane | None:
        """Return the lane for ``stance`` after a tick of the separate kernels, or None."""
        robot, qp, solver = ctl.robot, ctl.qp, ctl.solver
        ft = qp.force_task
        if (
            type(solver) is not DaqpSolver
            or robot._batched != (True, True)
            or qp._weights._table is None
            or (ft is not None and ft.references)
        ):
            return None
        contacts = qp._active(stance)
        tasks = qp._enabled_tasks()
        extra = tuple((con, con.num_rows(robot)) for con in qp.inequalities)
        ws = qp._workspaces.get((contacts, tasks, tuple(k for _, k in extra)))
        fused = None if ws is None else ws.fused
        if (
            fused is None
            or fused.generic
            or not fused.scalar_posture
            or fused.static is None
            or fused.table is None
            or fused.epoch != (robot._batch_jac.epoch, robot._batch_drift.epoch)
            or any(con is not fused.bb and con is not fused.sp for con, _ in extra)
            or any(type(con) not in (BaseBounds, SupportPolygon) for con, _ in extra)
        ):
            return None
        t_gather = fused.gather_table()[0]
        direct = solver._direct_lane(ws.problem)
        jac = robot._batch_jac.views.get(ctl.ee.frame_id)
        if t_gather is None or direct is None or jac is None:
            return None
        tail = _kernels.pack(
            _kernels.LEGGED_TAIL_SPEC,
            (fused.static[0], fused.static[1], ws.arrays[2], robot.actuated_v, jac, ctl._arm_v,
             ctl.ee.target_velocity, ctl._arm_friction, ctl._friction_out, ctl._arm_a,
             robot.model.damping, robot.n_base),
        )  # fmt: skip
        base = (
            _kernels.pack(_kernels.LEGGED_BASE_SPEC, (fused.base.target_velocity, fused.base_vt))
            if fused.base is not None
            else np.zeros(0, dtype=np.int64)
        )
        if tail is None or base is None:
            return None
        stack, t_daqp = direct
        table = _kernels.pack(
            _kernels.LEGGED_TICK_SPEC,
            (qp._weights._table, t_gather, fused.params, fused.table, fused.jl, t_daqp, tail,
             base),
        )  # fmt: skip
        if table is None:  # pragma: no cover - its parts packed
            return None
        lane = cls()
        lane.keys = cls.sources(ctl)
        lane.task_arrays = TaskArrays(qp.tasks, tasks, fused.kinds)
        lane.inequalities = list(qp.inequalities)
        lane.ineq_rows = extra
        lane.epoch = fused.epoch
        lane.mask = int(_kernels.positive_mask(qp._weights._table))
        # what the tables point to, kept alive (the robot's, the workspace's and the
        # fused tables' own arrays live as long as those objects)
        lane.alive = (
            fused.static, t_gather, t_daqp, tail, base, jac, robot.model.damping,
            robot.actuated_v, ctl._arm_v, ctl._arm_friction, ctl._friction_out, ctl._arm_a,
        )  # fmt: skip
        lane.table, lane.fused, lane.contacts, lane.cpar = table, fused, contacts, fused.cpar
        cpar = fused.cpar
        if not (
            cpar.dtype == np.float64
            and cpar.shape == (len(contacts), 4)
            and cpar.flags.c_contiguous
        ):
            return None  # pragma: no cover - the fused build's own array
        lane.cpar_pack = struct.Struct(f"{cpar.size}d")
        # (a memoryview of an empty array cannot be cast: no contact, nothing to write)
        lane.cpar_mem = memoryview(cpar).cast("B") if cpar.size else memoryview(bytearray())
        lane.ws, lane.stack, lane.Jc, lane.problem = ws, stack, ws.Jc, ws.problem
        lane.last = (contacts, ws.Jc)
        lane.n, lane.na = ws.problem.n, robot.actuated_v.shape[0]
        lane.solution = None
        lane.hand = None
        # run() takes only a stance's first tick after a contact change (run_walking the
        # others): its kernel's code loaded now, not at the walk's first contact change
        _compiled.preload(_kernels.legged_tick, (table, lane.mask, robot.v, *lane._inputs(ctl)))
        return lane

    def holds(self, ctl: LeggedManipulatorController) -> bool:
        """Whether the lane's tables still describe ``ctl``'s tick (see the class)."""
        robot, qp, solver, keys = ctl.robot, ctl.qp, ctl.solver, self.keys
        if not (
            # sources(), in its order, compared in line (the check runs every tick)
            solver is keys[0]
            and qp.joint_limits is keys[1]
            and qp.force_task is keys[2]
            and qp._weights is keys[3]
            and ctl.ee.target_velocity is keys[4]
            and robot._batch_jac.epoch == self.epoch[0]
            and robot._batch_drift.epoch == self.epoch[1]
            and robot._batched == (True, True)
            and self.task_arrays.hold(qp.tasks)
            and qp.inequalities == self.inequalities
            and solver.primal_tol == 1e-6
            and solver.iter_limit == 1000
        ):
            return False
        for con, k in self.ineq_rows:
            if con.num_rows(robot) != k:
                return False
        ft = keys[2]
        return ft is None or not ft.references

    def _inputs(self, ctl: LeggedManipulatorController) -> tuple:
        """Return ``_kernels.legged_tick``'s arguments after ``(table, mask, v)``.

        The per-tick values the build reads (the contacts' gains and force scales, their
        friction rows, the bounds' limits, the support feet, the force task's weight) and
        the answer's and torques' new arrays, ``x`` and ``tau``, last.
        """
        robot, qp, fused = ctl.robot, ctl.qp, self.fused
        # the contacts' gains, force bounds and scales, row by row: one struct write
        # into the array's memory (~1/2 the time of a numpy row assignment per contact)
        self.cpar_pack.pack_into(self.cpar_mem, 0, *_chain(map(_CPAR, self.contacts)))
        qp._friction_blocks(self.ws, self.contacts)  # (a contact's set_normal rewrites them)
        ft = qp.force_task
        force = ft is not None and ft.enabled and len(self.contacts) > 0
        bb_lo, bb_hi, bb_h, sp_ids, pts, sp_margin, sp_h = fused.extra_args(robot)
        limits = qp.joint_limits
        post = fused.posture
        return (
            robot.q, post.target if post is not None else fused.no_q, robot.tau_max,
            qp.regularization, ft.weight if force else -1.0,
            ft.total_mass * ft.gravity / len(self.contacts) if force else 0.0,
            bb_lo, bb_hi, bb_h, sp_ids, pts, sp_margin, sp_h, limits is not None,
            limits.horizon if limits is not None else 0.0,
            limits.dt if limits is not None else 0.0, _DAQP_INF, np.empty(self.n),
            np.empty(self.na),
        )  # fmt: skip

    def _finish(
        self, ctl: LeggedManipulatorController, x: np.ndarray, tau: np.ndarray, viol: float
    ) -> tuple[QPSolution, np.ndarray] | None:
        """Return the kernel's answer as ``run``'s result (None: the enabled tasks changed)."""
        if viol == -1.0:
            return None
        ctl.qp._last = self.last  # (contacts, Jc): what InverseDynamicsQP.torques reads
        #: the last solve's answer, on :attr:`problem` (for checks such as the fuzz's)
        self.solution = ctl.solver._direct_result(self.stack, x, viol)
        return self.solution, tau

    def run(self, ctl: LeggedManipulatorController) -> tuple[QPSolution, np.ndarray] | None:
        """Run the kernel: ``(solution, torques)``, None when the enabled tasks changed.

        The torques are only meaningful when the solution is ok.
        """
        args = self._inputs(ctl)
        viol = _kernels.legged_tick(self.table, self.mask, ctl.robot.v, *args)
        return self._finish(ctl, args[-2], args[-1], viol)

    def hand_table(self, w: dict, leg: np.ndarray) -> np.ndarray | None:
        """Return ``walk_legged_tick``'s hand-off table for the compiled tick's arrays ``w``.

        ``leg``: the gait scheduler's leg array. Made once per set of the locomotion
        kernel's arrays (``w["static"]``) and stance mask, then kept: each leg's row in
        the lane's contact parameters or, for a swing leg, its foot task's target
        translation (a view of the task's SE3, which the lane's task check keeps the same
        object). None when it does not pack.
        """
        hand = self.hand
        if hand is not None and hand[0] is w["static"] and hand[1] == w["mask"]:
            return hand[2]
        if not self.cpar.shape[0]:
            return None
        rows, targets, pairs = [], [], []
        for i, stance in w["split"]:
            if stance:
                c = w["contacts"][i]
                pairs.append((c, i))
                rows.append(next((k for k, o in enumerate(self.contacts) if o is c), -2))
                targets.append(self.cpar[0])  # (not read)
            else:
                rows.append(-1)
                targets.append(w["tasks"][i]._target_flat()[0])
        if len(rows) != len(w["tasks"]):
            return None
        rows_a = np.array(rows, dtype=np.int64)
        table = _kernels.pack(
            wc.HAND_SPEC + " d1" * len(rows), (leg, self.cpar, w["foot_p"], rows_a, *targets)
        )
        if table is None:
            return None
        # (keeps alive what the table points to)
        self.hand = (w["static"], w["mask"], table, pairs, rows_a, targets, leg)
        return table

    def run_walking(
        self, ctl: LeggedManipulatorController, w: dict, per_tick: tuple, t_fb: np.ndarray
    ) -> tuple[int, tuple[QPSolution, np.ndarray] | None]:
        """Run the locomotion tick and, when the stance holds, this lane's, as one kernel.

        ``(flags, result)``: the locomotion kernel's flags and :meth:`run`'s result, or
        None when the lane did not run (the stance or walking flag changed, or the
        enabled tasks did: then the caller goes on as after the locomotion kernel alone).
        """
        args = self._inputs(ctl)
        flags, viol = wc.walk_legged_tick(
            t_fb, w["table"], *per_tick, self.hand[2], w["mask"], int(ctl._walking),
            self.table, self.mask, *args,
        )  # fmt: skip
        if viol == -2.0:
            return flags, None
        return flags, self._finish(ctl, args[-2], args[-1], viol)
