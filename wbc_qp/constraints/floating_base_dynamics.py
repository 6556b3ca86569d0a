"""FloatingBaseDynamics: the unactuated rows of the equations of motion."""

from __future__ import annotations

import numpy as np

from wbc_qp.model import RobotModel


class FloatingBaseDynamics:
    """Equality ``M_u a + h_u = J_cu^T f`` on the 6 unactuated (base) rows.

    Over ``x = [a, f]``: ``[M_u, -J_cu^T] x = -h_u``. A fixed-base robot has no rows.
    """

    def rows(
        self, robot: RobotModel, contact_jacobians: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> None:
        """Write the rows into ``A`` (n_base x n) and ``b`` (n_base,) in place.

        Args:
            robot: the updated robot model.
            contact_jacobians: stacked contact Jacobians (3 nc x nv).
            A: destination block (n_base x n).
            b: destination block (n_base,).
        """
        nb, nv = robot.n_base, robot.nv
        if nb == 0:
            return
        A[:, :nv] = robot.M[:nb]
        np.negative(contact_jacobians[:, :nb].T, out=A[:, nv:])
        np.negative(robot.nle[:nb], out=b)


class TorqueLimits:
    """Inequality ``-tau_max <= M_a a + h_a - J_ca^T f <= tau_max`` on actuated rows."""

    def rows(
        self,
        robot: RobotModel,
        contact_jacobians: np.ndarray,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
    ) -> None:
        """Write the rows into ``C`` (na x n), ``lo`` and ``hi`` (na,) in place."""
        idx, nv = robot.actuated_index, robot.nv
        C[:, :nv] = robot.M[idx]
        np.negative(contact_jacobians[:, idx].T, out=C[:, nv:])
        h = robot.nle[idx]
        tau_max = robot.tau_max[idx]
        np.subtract(np.negative(tau_max), h, out=lo)
        np.subtract(tau_max, h, out=hi)
