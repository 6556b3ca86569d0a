"""PointContact: a rigid point contact with a linearized friction cone."""

from __future__ import annotations

import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.model import RobotModel


class PointContact:
    """Rigid point contact of frame ``frame`` on a surface of normal ``normal``.

    As a constraint it keeps the contact point still, ``J_c a + dJ_c v = -kd J_c v``
    (the right side damps residual sliding), and bounds its force ``f`` (world axes,
    3 variables) by a 4-sided friction pyramid ``|f . t_i| <= mu f . n`` and
    ``fmin <= f . n <= fmax * force_scale``. ``force_scale`` in [0, 1] ramps the normal
    force limit at lift-off and touch-down.

    Args:
        robot: the robot model (resolves the frame).
        frame: contact frame name (a foot centre, for example).
        mu: friction coefficient (> 0) of the pyramid (use the inner pyramid of the real
            cone: ``mu_real / sqrt(2)`` is conservative).
        fmin: minimum normal force in [N] (>= 0).
        fmax: maximum normal force in [N] (> fmin).
        normal: surface normal in world axes.
        kd: contact-velocity damping in [1/s].
    """

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        mu: float = 0.6,
        fmin: float = 0.0,
        fmax: float = 700.0,
        normal=(0.0, 0.0, 1.0),
        kd: float = 10.0,
    ) -> None:
        if not (np.isfinite(mu) and mu > 0):
            raise ConfigurationError(f"mu must be finite and > 0; got {mu}")
        if not (np.isfinite(fmin) and fmin >= 0):
            raise ConfigurationError(f"fmin must be finite and >= 0; got {fmin}")
        if not (np.isfinite(fmax) and fmax > fmin):
            raise ConfigurationError(f"fmax must be finite and > fmin ({fmin}); got {fmax}")
        n = np.asarray(normal, dtype=float).reshape(3)
        if not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise ConfigurationError(f"normal must be a finite non-zero 3-vector; got {normal}")
        self.name = frame
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.mu, self.fmin, self.fmax, self.kd = float(mu), float(fmin), float(fmax), float(kd)
        self.normal = n / np.linalg.norm(n)
        self.force_scale = 1.0
        self.set_normal(self.normal)

    def set_normal(self, normal: np.ndarray) -> None:
        """Set the surface normal (world axes) and rebuild the pyramid rows."""
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        self.normal = n
        mu = self.mu
        #: 5 x 3 rows: four pyramid faces (<= 0) then the normal component
        self.friction_matrix = np.array([t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n, n])

    def set_force_scale(self, scale: float) -> None:
        """Scale the normal-force limit by ``scale`` in [0, 1] (contact ramps)."""
        self.force_scale = min(1.0, max(0.0, float(scale)))

    def normal_force_bounds(self) -> tuple[float, float]:
        """Return ``(fmin, fmax)`` in [N] of the normal force, ramped by ``force_scale``."""
        fmax = self.fmax * self.force_scale
        return min(self.fmin, fmax), fmax

    def force_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the (5,) lower and upper bounds of ``friction_matrix @ f``."""
        fmin, fmax = self.normal_force_bounds()
        return (
            np.array([-np.inf, -np.inf, -np.inf, -np.inf, fmin]),
            np.array([0.0, 0.0, 0.0, 0.0, fmax]),
        )

    def fill_acceleration_rows(
        self, robot: RobotModel, A: np.ndarray, b: np.ndarray, row: int
    ) -> None:
        """Write :meth:`acceleration_rows` into ``A[row:row + 3, :nv]`` and ``b[row:...]``."""
        if _compiled.ENABLED:
            fid = self.frame_id
            _kernels.contact_rows(
                robot.frame_jacobian(fid), robot.frame_drift(fid), robot.v, self.kd, A, b, row
            )
            return
        A[row : row + 3, : robot.nv], b[row : row + 3] = self.acceleration_rows(robot)

    def acceleration_rows(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(J_c, rhs)`` (3 x nv, 3) of ``J_c a = rhs``."""
        J = robot.frame_jacobian(self.frame_id)[:3]
        rhs = -robot.frame_drift(self.frame_id)[:3] - self.kd * (J @ robot.v)
        return J, rhs
