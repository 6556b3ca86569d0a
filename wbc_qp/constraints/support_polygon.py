"""SupportPolygon: keep the centre of mass over the stance feet, with a margin."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2-D points (monotone chain)."""
    pts = sorted(map(tuple, points))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


class SupportPolygon:
    """CoM acceleration bounds that keep the CoM inside the stance feet's polygon.

    For each edge of the convex hull of the stance feet (horizontal plane), with outward
    normal ``n`` and offset ``b``, the row keeps the CoM predicted over the horizon
    ``h`` inside the polygon shrunk by ``margin``:
    ``n . (c + c_dot h + c_ddot h^2 / 2) <= b - margin``. With fewer than three stance
    feet (a trot) there is no polygon and no rows. A state already outside only asks
    the CoM to move back.

    Args:
        robot: floating-base robot model.
        margin: distance in [m] kept from the polygon's edges (>= 0).
        horizon: look-ahead ``h`` in [s] (> 0).
    """

    def __init__(self, robot: RobotModel, margin: float = 0.05, horizon: float = 0.2) -> None:
        if not (np.isfinite(margin) and margin >= 0):
            raise ConfigurationError(f"margin must be finite and >= 0; got {margin}")
        if not (np.isfinite(horizon) and horizon > 0):
            raise ConfigurationError(f"horizon must be finite and > 0; got {horizon}")
        self.margin, self.horizon = float(margin), float(horizon)
        self._feet: list[int] = []
        self._feet_ids = np.zeros(0, dtype=np.int64)
        #: the stance :meth:`set_stance` was last given (a repeat changes nothing)
        self._stance: tuple = ()

    @property
    def feet(self) -> list[int]:
        """The stance feet's frame ids (set by :meth:`set_stance`, or assigned)."""
        return self._feet

    @feet.setter
    def feet(self, ids: Sequence[int]) -> None:
        self._feet = [int(f) for f in ids]
        self._feet_ids = np.array(self._feet, dtype=np.int64).reshape(-1)
        self._stance = ()

    def set_stance(self, robot: RobotModel, frames: Sequence[str]) -> None:
        """Set the stance feet (frame names) for the next :meth:`rows`."""
        key = self._stance
        if key and key[0] is robot and key[1] is frames:  # the same tuple again
            return
        key = (robot, tuple(frames))  # (a tuple's tuple() is itself)
        if key != self._stance:
            self.feet = [robot.frame_id(f) for f in frames]
        self._stance = key

    def _feet_array(self) -> np.ndarray:
        """Return the feet's frame ids as an int64 array."""
        return self._feet_ids

    def num_rows(self, robot: RobotModel) -> int:
        """Return the number of rows of :meth:`rows` (one per stance foot; 0 below 3)."""
        k = len(self.feet)
        return k if k >= 3 else 0

    def fill_rows(
        self, robot: RobotModel, C: np.ndarray, lo: np.ndarray, hi: np.ndarray, row: int
    ) -> None:
        """Write :meth:`rows` into ``C[row:row + k, :nv]``, ``lo``, ``hi`` (k = num_rows)."""
        k = self.num_rows(robot)
        if not k:
            return
        if not _compiled.ENABLED:
            C[row : row + k, : robot.nv], lo[row : row + k], hi[row : row + k] = self.rows(robot)
            return
        pts = np.empty((k, 2))
        _kernels.gather_xy(robot.frame_poses(), self._feet_array(), pts)
        _kernels.support_rows(
            pts,
            robot.com(),
            robot.com_velocity(),
            robot.com_drift(),
            robot.com_jacobian(),
            self.margin,
            self.horizon,
            C,
            lo,
            hi,
            row,
        )

    def rows(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(C_a, lo, hi)`` with ``lo <= C_a a <= hi``."""
        if len(self.feet) < 3:
            return np.zeros((0, robot.nv)), np.zeros(0), np.zeros(0)
        pts = np.array([robot.frame_placement(f).translation[:2] for f in self.feet])
        hull = _hull_2d(pts)
        # the update's CoM, its velocity and Jacobian; the drift from its accelerations
        c = robot.com()[:2]
        cd = robot.com_velocity()[:2]
        drift = robot.com_drift()[:2]
        Jc = robot.com_jacobian()[:2]
        edges = np.concatenate((hull[1:], hull[:1])) - hull
        normals = np.empty_like(edges)  # outward for a CCW hull
        normals[:, 0] = edges[:, 1]
        normals[:, 1] = -edges[:, 0]
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        b = np.einsum("ij,ij->i", normals, hull) - self.margin
        h = self.horizon
        C = normals @ Jc
        hi = 2.0 * (b - normals @ (c + cd * h)) / h**2 - normals @ drift
        hi = np.maximum(hi, -normals @ drift - 2.0 * (normals @ cd) / h)  # outside: move back
        # pad to one row per foot so the QP's structure does not change with the hull
        k = len(self.feet)
        C_out = np.zeros((k, robot.nv))
        hi_out = np.full(k, np.inf)
        C_out[: len(hi)] = C
        hi_out[: len(hi)] = hi
        return C_out, np.full(k, -np.inf), hi_out
