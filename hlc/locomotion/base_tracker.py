"""BaseTracker: the QP controller's base reference, run beside a policy as its input.

wbc_qp's controller does not only follow the commanded velocity: it tracks a base
*pose* reference, the command integrated over time (:class:`wbc_qp.locomotion.
BaseReference`, position pulled within 0.1 m of the measured base, yaw not clamped),
anchored over the feet while standing (:meth:`BaseReference.anchor`). Its torques
therefore depend on the reference's error, which a policy imitating it cannot see in its
proprioception. This class runs the same reference under the same rule, so the ``rl``
backend and the DAgger data expose the same ``base_ref_error`` observation: the
reference minus the measured base in the base's heading frame, (dx, dy, dyaw).
"""

from __future__ import annotations

import math

import numpy as np

from wbc_qp.controllers import b1z1_config
from wbc_qp.locomotion import BaseReference

#: Size of :meth:`BaseTracker.update`'s output.
BASE_REF_DIM = 3


def _rz2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def b1_base_reference() -> BaseReference:
    """Return the B1's base reference as wbc_qp's controller builds it (ranges, no v_y)."""
    cfg = b1z1_config()
    return BaseReference(
        v_x_range=cfg.v_x_range, v_y_range=(0.0, 0.0), yaw_rate_range=cfg.yaw_rate_range
    )


class BaseTracker:
    """The controller's base reference driven by the command and the measured base."""

    def __init__(self) -> None:
        #: the reference (its ``target`` is the desired pose)
        self.ref = b1_base_reference()

    @property
    def ref_xy(self) -> np.ndarray:
        """The desired base (x, y) in [m], (2,); zeros before the first reset or update."""
        target = self.ref.target
        return np.zeros(2) if target is None else target.position

    @property
    def ref_yaw(self) -> float:
        """The desired base yaw in [rad]; 0 before the first reset or update."""
        target = self.ref.target
        return 0.0 if target is None else target.yaw

    def reset(self, base_pos: np.ndarray, yaw: float, feet: np.ndarray) -> None:
        """Start at the measured base (3,) and yaw; ``feet``: (4, 3) foot centres [m]."""
        self.ref = b1_base_reference()
        self.ref.reset(base_pos, yaw)
        self.ref.set_anchor(base_pos, yaw, feet)

    def take_over(self, other: BaseReference) -> None:
        """Continue from another owner's reference (a controller's ``base_ref``)."""
        self.ref = b1_base_reference()
        self.ref.take_over(other)

    def update(
        self,
        dt: float,
        v_x: float,
        yaw_rate: float,
        base_pos: np.ndarray,
        yaw: float,
        feet: np.ndarray,
        standing: bool,
    ) -> np.ndarray:
        """Advance by ``dt`` [s]; return (dx, dy, dyaw) of reference minus measured base.

        ``standing``: the gait switch's ``standing`` (anchor the reference over ``feet``).
        """
        base_pos = np.asarray(base_pos, float)
        self.ref.update(
            dt, v_x=v_x, yaw_rate=yaw_rate, measured_position=base_pos, measured_yaw=yaw
        )
        if standing:
            self.ref.anchor(feet)
        return self.error(base_pos, yaw)

    def error(self, base_pos: np.ndarray, yaw: float) -> np.ndarray:
        """Return the reference minus the measured base: heading-frame (dx, dy), dyaw."""
        d = _rz2(yaw).T @ (self.ref_xy - np.asarray(base_pos, float)[:2])
        dyaw = math.remainder(self.ref_yaw - yaw, 2 * math.pi)
        return np.array([d[0], d[1], dyaw])
