"""QpsolversSolver: exact active-set backends (DAQP, quadprog) through qpsolvers."""

from __future__ import annotations

import numpy as np
import qpsolvers

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.solvers.solution import QPSolution


class QpsolversSolver:
    """Solve :class:`QPProblem` s with a qpsolvers backend (cross-checks, tests).

    Args:
        solver: a qpsolvers backend name installed here, e.g. ``"daqp"`` or ``"quadprog"``.
        check_tolerance: accepted constraint violation.
    """

    def __init__(self, solver: str = "daqp", check_tolerance: float = 1e-6) -> None:
        if solver not in qpsolvers.available_solvers:
            raise ConfigurationError(
                f"solver must be one of {qpsolvers.available_solvers}; got {solver!r}"
            )
        self.solver = solver
        self.check_tolerance = float(check_tolerance)

    def solve(self, p: QPProblem) -> QPSolution:
        """Solve ``p`` from scratch."""
        rows_u = np.isfinite(p.u)
        rows_l = np.isfinite(p.l)
        G = np.vstack([p.C[rows_u], -p.C[rows_l]])
        h = np.concatenate([p.u[rows_u], -p.l[rows_l]])
        lb = np.where(np.isfinite(p.lb), p.lb, -1e20)
        ub = np.where(np.isfinite(p.ub), p.ub, 1e20)
        x = qpsolvers.solve_qp(
            p.H,
            p.g,
            G if G.size else None,
            h if h.size else None,
            p.A if p.A.size else None,
            p.b if p.b.size else None,
            lb,
            ub,
            solver=self.solver,
        )
        if x is None or not np.all(np.isfinite(x)):
            return QPSolution(None, False, "NO_SOLUTION")
        viol = p.violation(x)
        ok = viol <= self.check_tolerance
        return QPSolution(x if ok else None, ok, "SOLVED" if ok else "INACCURATE", 0, False, viol)
