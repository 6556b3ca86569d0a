"""Task: a weighted least-squares objective on the robot's motion.

A task has an *output* ``y(q)`` whose velocity is ``J(q) v`` and a target ``y*`` with a
target velocity and a feed-forward acceleration. Subclasses only say how to compute
the error ``e = y* (-) y``, the Jacobian ``J``, the drift ``dJ/dt v`` and the target
velocity; the base class turns them into references for both formulations:

- inverse dynamics (over accelerations ``a``): ``J a = a_ff + kp e + kd (v* - J v) - dJ v``
- differential IK (over velocities ``v``): ``J v = v* + gain e``

A task contributes ``|| W^(1/2) (J x - ref) ||^2`` with ``W = weight * row_weights``;
a zero weight is the same as no task.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel

_FLOAT = np.dtype(float)


def _se3_shares_memory() -> bool:
    """Whether a ``pinocchio.SE3``'s translation and rotation are views of its storage.

    (eigenpy's default: the rotation a column-major view.) Then a task can keep flat
    views of its target and a kernel read them without touching the SE3 each tick.
    """
    T = pin.SE3.Identity()
    flat = T.rotation.reshape(9, order="F")
    t = T.translation
    T.translation = np.array([1.0, 2.0, 3.0])
    T.rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return bool(t[1] == 2.0 and flat[1] == 1.0 and flat[3] == -1.0)


#: see :func:`_se3_shares_memory`
SE3_VIEWS = _se3_shares_memory()


class SE3Target:
    """Mixin: a ``target`` SE3 with flat views of its numbers for the fused kernel.

    :meth:`_target_flat` returns the target's translation (3,) and its rotation (9,
    column-major) as views of the SE3's own storage where eigenpy shares it
    (:data:`SE3_VIEWS`): made once per target object, they follow its in-place edits
    (``target.translation = p``). Elsewhere they are fresh copies per call.
    """

    _target: pin.SE3
    _views_of: pin.SE3 | None = None

    @property
    def target(self) -> pin.SE3:
        """The target placement (world frame)."""
        return self._target

    @target.setter
    def target(self, value: pin.SE3) -> None:
        self._target = value

    def _target_flat(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the target's translation (3,) and column-major rotation (9,)."""
        T = self._target
        if not SE3_VIEWS:
            return T.translation, T.rotation.ravel(order="F")
        if self._views_of is not T:
            self._flat = (T.translation, T.rotation.reshape(9, order="F"))
            self._views_of = T
        return self._flat


def _as_rows(name: str, value: float | np.ndarray, dim: int, minimum: float = 0.0) -> np.ndarray:
    if isinstance(value, float) and np.isfinite(value) and value >= minimum:  # fast path
        return np.full(dim, value)
    arr = (
        np.broadcast_to(np.asarray(value, dtype=float), (dim,)).copy()
        if np.ndim(value) == 0
        else np.asarray(value, dtype=float)
    )
    if arr.shape != (dim,):
        raise ConfigurationError(f"{name} must be a scalar or have shape ({dim},); got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < minimum):
        raise ConfigurationError(f"{name} must be finite and >= {minimum}; got {arr}")
    return arr


#: every task's :attr:`Task.rebinds` bumps summed, process-wide: a holder that saw this
#: count and sees it again knows that no task rebound a watched attribute since (one
#: read in place of one count per task)
REBIND_EPOCH = [0]

#: the task attributes whose objects compiled code may hold on to between ticks (the
#: controllers' one-kernel lanes read them through tables of their addresses)
WATCHED_ATTRIBUTES = frozenset(
    {
        "weight", "kp", "kd", "target_velocity", "target_acceleration", "target", "_target",
        "target_velocity_world",
    }
)  # fmt: skip


class Task(ABC):
    """Base class of every motion task.

    Args:
        dim: number of task rows.
        weight: scalar or per-row weight (>= 0).
        kp: proportional gain in [1/s^2] (inverse dynamics), scalar or per row.
        kd: derivative gain in [1/s], scalar or per row.
        ik_gain: differential-IK error gain in [1/s].
        name: label used in diagnostics.
    """

    def __init__(
        self,
        dim: int,
        weight: float | np.ndarray = 1.0,
        kp: float | np.ndarray = 100.0,
        kd: float | np.ndarray = 20.0,
        ik_gain: float = 10.0,
        name: str = "",
    ) -> None:
        self.dim = dim
        self.weight = _as_rows("weight", weight, dim)
        self.kp = _as_rows("kp", kp, dim)
        self.kd = _as_rows("kd", kd, dim)
        if not np.isfinite(ik_gain) or ik_gain < 0:
            raise ConfigurationError(f"ik_gain must be finite and >= 0; got {ik_gain}")
        self.ik_gain = float(ik_gain)
        self.name = name or type(self).__name__
        self.target_velocity = np.zeros(dim)
        self.target_acceleration = np.zeros(dim)

    #: how many times one of this task's :data:`WATCHED_ATTRIBUTES` was bound to another
    #: object (or to its first): a holder of those objects compares it with the count it
    #: saw, one integer per task in place of an identity check per attribute
    rebinds: int = 0

    def __setattr__(self, name: str, value: object) -> None:
        # count the rebinding of a watched attribute to another object (a property such
        # as an SE3 target's counts through the attribute its setter binds)
        if name in WATCHED_ATTRIBUTES:
            d = self.__dict__
            if (
                d[name] is not value
                if name in d
                else not isinstance(getattr(type(self), name, None), property)
            ):
                d["rebinds"] = d.get("rebinds", 0) + 1
                REBIND_EPOCH[0] += 1
        object.__setattr__(self, name, value)

    def set_weight(self, weight: float | np.ndarray) -> None:
        """Change the weight (scalar or per row)."""
        self.weight = _as_rows("weight", weight, self.dim)

    #: ``enabled``'s last answer and the weight bytes it was computed from
    _enabled_key: bytes | None = None
    _enabled_value: bool = False

    @property
    def enabled(self) -> bool:
        """Whether any row has a positive weight."""
        w = self.weight
        # cached per weight value (~0.3 us against ~4 us for the reduction); keyed by the
        # weight's bytes, so it holds when the array is reassigned or changed in place
        if type(w) is not np.ndarray or w.dtype is not _FLOAT:
            return bool((w > 0).any())
        key = w.tobytes()
        if key != self._enabled_key:
            self._enabled_value = bool((w > 0).any())
            self._enabled_key = key
        return self._enabled_value

    @abstractmethod
    def compute_error(self, robot: RobotModel) -> np.ndarray:
        """Return the error ``e = y* (-) y`` (dim,) at the robot's current state."""

    @abstractmethod
    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        """Return ``J`` (dim x nv): the task output's velocity is ``J v``."""

    @abstractmethod
    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        """Return ``dJ/dt v`` (dim,): the output's acceleration at ``a = 0``."""

    def acceleration_reference(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(J, ref)`` for the inverse-dynamics objective ``|J a - ref|^2_W``."""
        J = self.compute_jacobian(robot)
        e = self.compute_error(robot)
        ref = (
            self.target_acceleration
            + self.kp * e
            + self.kd * (self.target_velocity - J @ robot.v)
            - self.compute_drift(robot)
        )
        return J, ref

    def fill_acceleration_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """Write :meth:`acceleration_reference` into ``J[row:row + dim]``, ``ref[row:...]``.

        What :class:`~wbc_qp.InverseDynamicsQP` calls. This default copies the
        reference's answer; the library's tasks override it with a compiled kernel (the
        same numbers, see :mod:`wbc_qp._compiled`), so a task written by a user needs
        only the three ``compute_*`` methods.
        """
        J_t, ref_t = self.acceleration_reference(robot)
        J[row : row + self.dim] = J_t
        ref[row : row + self.dim] = ref_t

    def velocity_reference(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(J, ref)`` for the differential-IK objective ``|J v - ref|^2_W``.

        ``ref = v* + ik_gain e``; the error is computed first, so a task that derives
        ``target_velocity`` in :meth:`compute_error` (the base task's heading frame) feeds
        this tick's target velocity forward.
        """
        J = self.compute_jacobian(robot)
        e = self.compute_error(robot)
        return J, self.target_velocity + self.ik_gain * e

    def fill_velocity_reference(
        self, robot: RobotModel, J: np.ndarray, ref: np.ndarray, row: int
    ) -> None:
        """Write :meth:`velocity_reference` into ``J[row:row + dim]``, ``ref[row:...]``.

        What :class:`~wbc_qp.DifferentialIKQP` calls; like
        :meth:`fill_acceleration_reference`, the library's tasks override it with a
        compiled kernel.
        """
        J_t, ref_t = self.velocity_reference(robot)
        J[row : row + self.dim] = J_t
        ref[row : row + self.dim] = ref_t

    #: ``_ik_rows``' gain and its arrays: the gain per row, zeros per row, zeros (6,)
    _ik_rows_of: float | None = None
    _ik_rows_value: tuple[np.ndarray, np.ndarray, np.ndarray] = ()

    def _ik_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(ik_gain per row, zeros(dim), zeros(6))``, cached per gain.

        The acceleration kernels' gains, damping and drift that turn their reference
        into the velocity reference ``v* + ik_gain e``.
        """
        if self._ik_rows_of != self.ik_gain:
            self._ik_rows_value = (
                np.full(self.dim, self.ik_gain),
                np.zeros(self.dim),
                np.zeros(6),
            )
            self._ik_rows_of = self.ik_gain
        return self._ik_rows_value
