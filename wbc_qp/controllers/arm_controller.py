"""ArmController: torque control of a fixed-base arm's end-effector pose."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.controllers._lanes import Backoff, TaskArrays
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.inverse_dynamics import InverseDynamicsQP, InverseDynamicsResult
from wbc_qp.model import RobotModel
from wbc_qp.solvers.daqp_solver import _INF as _DAQP_INF
from wbc_qp.solvers.daqp_solver import DaqpSolver
from wbc_qp.solvers.proxqp_solver import ProxQPSolver
from wbc_qp.tasks.frame_task import FrameTask
from wbc_qp.tasks.posture_task import PostureTask

#: accepted deviation of a target rotation from orthonormal (max |R^T R - I| entry)
ROTATION_TOLERANCE = 1e-6
#: joint damping of the fallback command in [N m s/rad]
FALLBACK_DAMPING = 2.0


def _check_pose(pose: object) -> None:
    """Raise unless ``pose`` is a finite ``pinocchio.SE3`` with a proper rotation."""
    if not isinstance(pose, pin.SE3):
        raise ConfigurationError(f"pose must be a pinocchio.SE3; got {type(pose).__name__}")
    p, R = pose.translation, pose.rotation
    if not (np.isfinite(p).all() and np.isfinite(R).all()):
        raise ConfigurationError(
            f"pose must have finite entries; got translation {p.tolist()}, rotation {R.tolist()}"
        )
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > ROTATION_TOLERANCE or np.linalg.det(R) <= 0:
        raise ConfigurationError(
            "pose.rotation must be a proper rotation (R^T R = I within "
            f"{ROTATION_TOLERANCE:g}, det R = +1); got max |R^T R - I| = {err:.3g}, "
            f"det R = {np.linalg.det(R):.3g}"
        )


def _check_twist(name: str, value: object, units: str) -> np.ndarray:
    """Return ``value`` as a new float array of shape (6,), raising unless it is finite."""
    allowed = f"{name} must be None or a finite array of shape (6,) ({units}, world axes)"
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{allowed}; got {value!r}") from exc
    if arr.shape != (6,):
        raise ConfigurationError(f"{allowed}; got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ConfigurationError(f"{allowed}; got {arr.tolist()}")
    return arr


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
        qp_max_iter: (``solver="proxqp"``) ProxQP outer-iteration limit per solve (a
            tick's QP converges in a few).
        qp_max_iter_in: ProxQP inner iterations per outer one: with ``qp_max_iter`` it
            bounds the time a failing solve can take (random states of
            ``benchmarks/fuzz_wbc.py``: up to 0.96 s at ProxQP's defaults of 1000 x 1500,
            8 ms at 50 x 50, with the same fallbacks).
        solver: ``"daqp"`` (:class:`~wbc_qp.solvers.DaqpSolver`, exact, cold, the
            default) or ``"proxqp"`` (:class:`~wbc_qp.solvers.ProxQPSolver`,
            warm-started, bounded by ``qp_max_iter`` x ``qp_max_iter_in``).

    Bad input raises :class:`~wbc_qp.exceptions.ConfigurationError`, naming what was
    wrong, and leaves the controller as it was: an unknown ``ee_frame`` (at
    construction), a non-finite or improper target (:meth:`set_target`), a ``q`` or
    ``v`` of the wrong length or with non-finite entries (:meth:`compute`). A finite
    target out of the arm's reach is valid input: the QP tracks it as closely as the
    joint and torque limits allow.

    Attributes:
        status: outcome of the last :meth:`compute`: ``"ok"`` (torques from the solved
            QP) or ``"qp_failed"`` (the QP had no accepted solution, even after the
            solver's cold retry, and the fallback torques were returned); ``"ok"``
            before the first call.
        fallbacks: number of :meth:`compute` calls that returned the fallback.
        cold_retry: whether the last solve needed the solver's cold re-solve.
        last: the decoded QP solution of the last successful :meth:`compute`, None
            after a fallback.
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
        qp_max_iter: int = 50,
        qp_max_iter_in: int = 50,
        solver: str = "daqp",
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
        if solver == "daqp":
            self.solver: DaqpSolver | ProxQPSolver = DaqpSolver()
        elif solver == "proxqp":
            self.solver = ProxQPSolver(max_iter=qp_max_iter, max_iter_in=qp_max_iter_in)
        else:
            raise ConfigurationError(f"solver must be 'daqp' or 'proxqp'; got {solver!r}")
        self.compensate_damping = compensate_damping
        if not (np.isfinite(ee_ki) and 0 <= ee_ki < ee_kp * ee_kd):
            raise ConfigurationError(f"ee_ki must be in [0, ee_kp * ee_kd); got {ee_ki}")
        self.ee_ki, self.integral_limit, self.dt = float(ee_ki), float(integral_limit), float(dt)
        self.integral = np.zeros(6)
        self.friction_feedforward = friction_feedforward
        self.friction_velocity = float(friction_velocity)
        self._feedforward = np.zeros(6)
        self._all_v = np.arange(robot.nv)
        self._tau_max = robot.tau_max[robot.actuated_v].copy()
        self._friction = np.array(robot.model.friction, dtype=float)
        self._friction_tau = np.zeros(robot.nv)
        self._no_damping = np.zeros(robot.nv)
        self._acc = np.zeros(6)  # the EE task's feed-forward plus integral term
        #: the actuated dofs are all of them, in order: the kernel adds the feed-forward
        #: (nv,) as it is
        self._all_actuated = np.array_equal(robot.actuated_v, self._all_v)
        # the last successful solve (x, the QP's torques), decoded into ``last`` on demand
        self._last_x: np.ndarray | None = None
        self._last_tau: np.ndarray | None = None
        self._last: InverseDynamicsResult | None = None
        #: whether a plain tick may run as one kernel (:class:`_ArmLane`; off: the
        #: kernels one by one, for the tests that compare the two), the lane, and the
        #: tries to make one
        self._lane = True
        self._arm_lane: _ArmLane | None = None
        self._lane_wait = Backoff()
        self.status = "ok"
        self.fallbacks = 0
        self.cold_retry = False

    @property
    def last(self) -> InverseDynamicsResult | None:
        """The decoded QP solution of the last successful :meth:`compute`, None after a fallback.

        Decoded on first access from the solve's ``x`` and the QP's torques (before the
        damping and friction terms and the clip), kept as they were then.
        """
        if self._last is None and self._last_x is not None:
            nv = self.robot.nv
            self._last = InverseDynamicsResult(self._last_x[:nv].copy(), {}, self._last_tau.copy())
        return self._last

    def set_target(
        self,
        pose: pin.SE3,
        velocity: np.ndarray | None = None,
        acceleration: np.ndarray | None = None,
    ) -> None:
        """Set the end-effector target (world frame) and its velocity and acceleration.

        Args:
            pose: target placement, a ``pinocchio.SE3`` with finite entries and a proper
                rotation (orthonormal within ``ROTATION_TOLERANCE``, determinant +1).
            velocity: target twist (6,), linear [m/s] then angular [rad/s], world axes
                (None: zero).
            acceleration: feed-forward acceleration (6,), [m/s^2] then [rad/s^2], world
                axes (None: zero).

        Raises:
            ConfigurationError: naming the invalid argument; nothing is changed then.
        """
        if _compiled.ENABLED:
            # the common case, checked by one kernel and written in place: the EE task's
            # target, velocity and feed-forward stay the same arrays, so the QP build's
            # table of their addresses holds (~10 us against ~60 for new ones)
            vel = self._fast_twist(velocity)
            acc = self._fast_twist(acceleration)
            if (
                isinstance(pose, pin.SE3)
                and vel is not None
                and acc is not None
                and _kernels.pose_check(pose.translation, pose.rotation, ROTATION_TOLERANCE) == 0
            ):
                target = self.ee.target
                target.translation, target.rotation = pose.translation, pose.rotation
                tv = self.ee.target_velocity
                if type(tv) is np.ndarray and tv.shape == (6,) and tv.dtype == np.float64:
                    tv[:] = vel
                else:
                    self.ee.target_velocity = np.array(vel, dtype=float)
                self._feedforward[:] = acc
                return
        _check_pose(pose)
        vel = np.zeros(6) if velocity is None else _check_twist("velocity", velocity, "m/s, rad/s")
        acc = (
            np.zeros(6)
            if acceleration is None
            else _check_twist("acceleration", acceleration, "m/s^2, rad/s^2")
        )
        self.ee.set_target(pose)
        self.ee.target_velocity = vel
        self._feedforward = acc

    _ZERO6 = np.zeros(6)
    _ZERO6.flags.writeable = False

    @classmethod
    def _fast_twist(cls, value: object) -> np.ndarray | None:
        """``value`` as a finite float (6,) array when it plainly is one (None: zero), else None."""
        if value is None:
            return cls._ZERO6
        if (
            type(value) is np.ndarray
            and value.shape == (6,)
            and value.dtype == np.float64
            and _kernels.all_finite2(value, value)
        ):
            return value
        return None

    def compute(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return the actuated torques (na,) in [N m] for state ``(q, v)``, never NaN.

        Sets :attr:`status`. When the QP has no accepted solution (the solver's
        answer failed its status and constraint-violation check, cold retry included),
        the result is the fallback: gravity compensation minus ``FALLBACK_DAMPING * v``
        on the actuated joints, clipped to the torque limits; then ``status`` is
        ``"qp_failed"``, :attr:`fallbacks` grows by one and :attr:`last` is None.

        Args:
            q: configuration (nq,), Pinocchio order.
            v: joint velocities (nv,).

        Raises:
            ConfigurationError: ``q`` or ``v`` has the wrong shape or a non-finite entry
                (nothing is changed then).
        """
        robot = self.robot
        lane = self._arm_lane if self._lane and _compiled.ENABLED else None
        # with a lane, the frame batches' kernel may be left to it (deferred: t_fb)
        t_fb = robot._update(q, v, lane is not None)
        q, v = robot.q, robot.v
        fast = None
        if lane is not None:
            if lane.holds(self):  # the kernel does the rest, the pose integral included
                fast = lane.run(self, t_fb)
                t_fb = None  # (the kernel ran the batches)
            if fast is None:
                self._arm_lane = None
        if t_fb is not None:
            robot._fill_batches(t_fb)
        if fast is not None:
            pass
        elif self.ee_ki > 0 and _compiled.ENABLED and self.ee.dim == 6:
            p_t, R_t = self.ee._target_flat()
            _kernels.pose_integral(
                p_t,
                R_t,
                robot.frame_poses(),
                self.ee.frame_id,
                self.dt,
                self.integral_limit,
                self.ee_ki,
                self._feedforward,
                self.integral,
                self._acc,
            )
            self.ee.target_acceleration = self._acc
        elif self.ee_ki > 0:
            e = self.ee.compute_error(robot)
            lim = self.integral_limit
            self.integral = np.minimum(np.maximum(self.integral + e * self.dt, -lim), lim)
            self.ee.target_acceleration = self._feedforward + self.ee_ki * self.integral
        else:
            self.ee.target_acceleration = self._feedforward  # (set_target's own array)
        if fast is None:
            sol = self.solver.solve(self.qp.build(copy=False))
        else:
            sol = fast[0]
        idx = robot.actuated_v
        self.cold_retry = bool(sol.cold_retry)
        self._last = None
        if not sol.ok:
            self._last_x = self._last_tau = None
            self.status = "qp_failed"
            self.fallbacks += 1
            tau = (
                pin.computeGeneralizedGravity(robot.model, robot.data, q)[idx]
                - FALLBACK_DAMPING * v[idx]
            )
            return np.minimum(np.maximum(tau, -self._tau_max), self._tau_max)
        self.status = "ok"
        if fast is not None:
            self._last_x, self._last_tau = sol.x, fast[1]
            return fast[2]
        tau_qp = self.qp.torques(sol.x)
        self._last_x, self._last_tau = sol.x, tau_qp
        if _compiled.ENABLED and self._all_actuated:
            if self._lane and self._arm_lane is None and self._lane_wait.due(None):
                self._arm_lane = _ArmLane.make(self)
                self._lane_wait.tried(None, self._arm_lane is not None)
            ff = self._friction_tau
            if self.friction_feedforward:
                _kernels.arm_friction(
                    self.ee.compute_jacobian(robot),
                    self._all_v,
                    self.ee.target_velocity,
                    self._friction,
                    1e-4,
                    ff,
                    self._all_v,
                    self.friction_velocity,
                )
            else:
                ff[:] = 0.0
            # + damping v + feed-forward, clipped, in one kernel
            tau = tau_qp.copy()
            damping = robot.model.damping if self.compensate_damping else self._no_damping
            _kernels.finish_torques(tau, damping, v, idx, ff, robot.tau_max)
            return tau
        tau = tau_qp
        if self.compensate_damping:
            tau = tau + robot.model.damping[idx] * v[idx]
        if self.friction_feedforward:
            J = self.ee.compute_jacobian(robot)
            v_ref = J.T @ np.linalg.solve(
                J @ J.T + 1e-4 * np.eye(J.shape[0]), self.ee.target_velocity
            )
            tau = tau + robot.model.friction[idx] * np.tanh(v_ref[idx] / self.friction_velocity)
        # np.minimum/maximum: the same numbers as np.clip at a third of its cost
        return np.minimum(np.maximum(tau, -self._tau_max), self._tau_max)


class _ArmLane:
    """An :class:`ArmController` tick as one kernel (``_kernels.arm_tick``).

    Made after a tick whose QP build was a plain one (``InverseDynamicsQP._lane``: no
    contacts, no extra rows, tasks the fused kernel fills itself), solved by DAQP's direct
    call, with every table packed. It keeps those tables and every object they point to
    that a caller may replace (the solver, the joint limits, the task list, each task's
    weight, gains, targets, the pose integral's arrays); it holds while all of these are
    still the controller's, by identity, and the robot's frame batches are the ones it
    was made with. Arrays changed in place need no check: the kernel reads them as the
    separate kernels do, except the task weights, whose enabled set the kernel checks
    itself. The numbers are those of the kernels one by one (a test runs both).
    """

    __slots__ = (
        "keys", "task_arrays", "epoch", "static", "mask", "integral", "t_fb", "table", "parts",
        "post_q", "stack", "Jc", "n", "na", "damping", "problem",
    )  # fmt: skip

    @staticmethod
    def sources(ctl: ArmController) -> tuple:
        """Return the objects the lane's tables depend on that a caller may replace.

        Besides these (the EE task's arrays the torques and the integral read), the lane
        holds only while the QP's tasks and their arrays are those it was made with
        (:class:`TaskArrays`) and it has no contacts and no extra inequalities.
        """
        qp, ee = ctl.qp, ctl.ee
        return (
            ctl.solver, qp.joint_limits, qp.force_task, qp._weights, ee.target_velocity,
            ee._target, ctl._feedforward, ctl.integral,
        )  # fmt: skip

    @classmethod
    def make(cls, ctl: ArmController) -> _ArmLane | None:
        """Return the lane for ``ctl``'s structure after a tick of the separate kernels, or None."""
        robot, qp, solver, ee = ctl.robot, ctl.qp, ctl.solver, ctl.ee
        integral = ctl.ee_ki > 0
        if (
            type(solver) is not DaqpSolver
            or ee.dim != 6
            or robot._batched != (True, True)
            or qp._weights._table is None
            # the EE task's feed-forward: the integral's output or set_target's own array
            or ee.target_acceleration is not (ctl._acc if integral else ctl._feedforward)
        ):
            return None
        plain = qp._lane()
        t_fb = robot._batches_pack()
        if plain is None or t_fb is None:
            return None
        ws, fused, t_gather, post_q = plain
        direct = solver._direct_lane(ws.problem)
        jac = robot._batch_jac.views.get(ee.frame_id)
        if direct is None or jac is None:
            return None
        tail = _kernels.pack(
            _kernels.ARM_TAIL_SPEC,
            (fused.static[0], fused.static[1], ws.Jc, robot.actuated_v, jac, ctl._all_v,
             ee.target_velocity, ctl._friction, ctl._friction_tau, ctl._all_v),
        )  # fmt: skip
        p_t, R_t = ee._target_flat()
        parts = (p_t, R_t, robot.frame_poses(), ctl._feedforward, ctl.integral, ctl._acc)
        t_int = _kernels.pack(_kernels.ARM_INTEGRAL_SPEC, parts)
        if tail is None or t_int is None or ee._target_flat()[0] is not p_t:
            return None
        stack, t_daqp = direct
        lane = cls()
        lane.table = _kernels.pack(
            _kernels.ARM_TICK_SPEC,
            (t_fb, qp._weights._table, t_gather, fused.params, fused.table, fused.jl, t_daqp,
             tail, t_int),
        )  # fmt: skip
        if lane.table is None:  # pragma: no cover - its parts packed
            return None
        lane.keys = cls.sources(ctl)
        lane.task_arrays = TaskArrays(qp.tasks, fused.tasks, fused.kinds)
        lane.epoch = (robot._batch_jac.epoch, robot._batch_drift.epoch)
        # (keep alive what the tables point to)
        lane.static = fused.static
        lane.parts = (
            t_fb, t_gather, t_daqp, tail, t_int, parts, ws, jac, robot.actuated_v, ctl._all_v,
            ctl._friction, ctl._friction_tau,
        )  # fmt: skip
        lane.mask = int(_kernels.positive_mask(qp._weights._table))
        lane.integral, lane.t_fb, lane.post_q = integral, t_fb, post_q
        lane.stack, lane.Jc, lane.problem = stack, ws.Jc, ws.problem
        lane.n, lane.na = ws.problem.n, robot.actuated_v.shape[0]
        # a view of the model's own storage (assignments to it write in place)
        lane.damping = robot.model.damping
        return lane

    def holds(self, ctl: ArmController) -> bool:
        """Whether the lane's tables still describe ``ctl``'s tick (see the class)."""
        robot, qp, ee, solver, keys = ctl.robot, ctl.qp, ctl.ee, ctl.solver, self.keys
        return (
            # sources(), in its order, compared in line (the check runs every tick)
            solver is keys[0]
            and qp.joint_limits is keys[1]
            and qp.force_task is keys[2]
            and qp._weights is keys[3]
            and ee.target_velocity is keys[4]
            and ee._target is keys[5]
            and ctl._feedforward is keys[6]
            and ctl.integral is keys[7]
            and robot._batch_jac.epoch == self.epoch[0]
            and robot._batch_drift.epoch == self.epoch[1]
            and robot._batched == (True, True)
            and (ctl.ee_ki > 0) is self.integral
            and self.task_arrays.hold(qp.tasks)
            and not qp.inequalities
            and not qp.contacts
            and solver.primal_tol == 1e-6
            and solver.iter_limit == 1000
        )

    def run(self, ctl: ArmController, t_fb: np.ndarray | None) -> tuple | None:
        """Run the tick's kernel: ``(solution, QP torques, torques)``, or None.

        ``t_fb``: the robot update's deferred frame batches (None: it ran them). None
        when the enabled tasks changed (the batches are filled then; the caller builds).
        """
        robot, qp, limits = ctl.robot, ctl.qp, self.keys[1]
        if t_fb is not None and t_fb is not self.t_fb:  # pragma: no cover - same epoch
            robot._fill_batches(t_fb)
            t_fb = None
        x, tau_qp, tau = np.empty(self.n), np.empty(self.na), np.empty(self.na)
        viol = _kernels.arm_tick(
            self.table, t_fb is not None, self.mask, robot.v, robot.q, self.post_q,
            robot.tau_max, qp.regularization, limits is not None,
            limits.horizon if limits is not None else 0.0,
            limits.dt if limits is not None else 0.0, _DAQP_INF, x,
            self.damping if ctl.compensate_damping else ctl._no_damping,
            ctl.friction_feedforward, ctl.friction_velocity, ctl.ee_ki, ctl.ee.frame_id,
            ctl.dt, ctl.integral_limit, tau_qp, tau,
        )  # fmt: skip
        if viol == -1.0:
            return None
        qp._last = ((), self.Jc)  # what InverseDynamicsQP.torques and recover read
        return ctl.solver._direct_result(self.stack, x, viol), tau_qp, tau
