"""BaseTracker: the QP controller's base reference, replicated as policy inputs.

wbc_qp's controller does not only follow the commanded velocity: it tracks a base
*pose* reference, the command integrated over time (:class:`wbc_qp.locomotion.
BaseReference`, position pulled within 0.1 m of the measured base, yaw not clamped),
re-anchored over the feet while standing. Its torques therefore depend on the
reference's error, which a policy imitating it cannot see in its proprioception. This
class runs the same reference with the same rule (:meth:`LeggedManipulatorController.
compute`: update under the command from the measured base; while the stand gait runs
with nothing pending, put it over the feet centroid at the initial offset), so the
``rl`` backend and the DAgger data expose the same ``base_ref_error`` observation:
the reference minus the measured base in the base's heading frame, (dx, dy, dyaw).
"""

from __future__ import annotations

import math

import numpy as np

from wbc_qp.controllers import b1z1_config
from wbc_qp.locomotion.base_reference import BaseReference

#: Size of :meth:`BaseTracker.update`'s output.
BASE_REF_DIM = 3


def _rz2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


class BaseTracker:
    """The controller's base reference driven by the command and the measured base."""

    def __init__(self) -> None:
        cfg = b1z1_config()
        self._ranges = dict(
            v_x_range=cfg.v_x_range, v_y_range=(0.0, 0.0), yaw_rate_range=cfg.yaw_rate_range
        )
        self.ref = BaseReference(**self._ranges)
        self.ref_xy = np.zeros(2)
        self.ref_yaw = 0.0
        self.offset = np.zeros(2)

    def reset(self, base_pos: np.ndarray, yaw: float, feet: np.ndarray) -> None:
        """Start at the measured base (3,) and yaw; ``feet``: (4, 3) foot centres [m]."""
        self.ref = BaseReference(**self._ranges)
        self.ref.reset(np.asarray(base_pos, float), float(yaw))
        self.ref_xy = np.asarray(base_pos, float)[:2].copy()
        self.ref_yaw = float(yaw)
        rel = np.asarray(base_pos, float) - np.mean(np.asarray(feet, float), axis=0)
        self.offset = _rz2(yaw).T @ rel[:2]

    def take_over(self, ref_xy: np.ndarray, ref_yaw: float, offset: np.ndarray) -> None:
        """Continue from a controller's reference (``ref_xy``, ``ref_yaw``, ``base_offset``)."""
        self.ref_xy = np.asarray(ref_xy, float)[:2].copy()
        self.ref_yaw = float(ref_yaw)
        self.offset = np.asarray(offset, float)[:2].copy()
        self.ref = BaseReference(**self._ranges)
        self.ref.reset(self.ref_xy, self.ref_yaw)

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
        """Advance by ``dt`` [s]; return (dx, dy, dyaw) of reference minus measured base."""
        base_pos = np.asarray(base_pos, float)
        target = self.ref.update(
            dt, v_x=v_x, yaw_rate=yaw_rate, measured_position=base_pos, measured_yaw=yaw
        )
        self.ref_xy = np.asarray(target.position[:2], float)
        self.ref_yaw = float(target.yaw)
        if standing:
            feet_xy = np.mean(np.asarray(feet, float), axis=0)[:2]
            self.ref_xy = feet_xy + _rz2(self.ref_yaw) @ self.offset
            self.ref.reset(np.r_[self.ref_xy, 0.0], self.ref_yaw)
        return self.error(base_pos, yaw)

    def error(self, base_pos: np.ndarray, yaw: float) -> np.ndarray:
        """Return the reference minus the measured base: heading-frame (dx, dy), dyaw."""
        d = _rz2(yaw).T @ (self.ref_xy - np.asarray(base_pos, float)[:2])
        dyaw = math.remainder(self.ref_yaw - yaw, 2 * math.pi)
        return np.array([d[0], d[1], dyaw])
