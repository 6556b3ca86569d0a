"""DaqpSolver: DAQP's dual active-set method on dense problems, called directly."""

from __future__ import annotations

import daqp
import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.solvers.solution import QPSolution

#: DAQP's infinity: bounds beyond it are free
_INF = 1e30
_EQUALITY = 5
_STATUS = {
    1: "SOLVED",
    2: "SOLVED_SOFT",
    -1: "PRIMAL_INFEASIBLE",
    -2: "CYCLING",
    -3: "UNBOUNDED",
    -4: "ITERATION_LIMIT",
    -5: "NONCONVEX",
    -6: "INITIAL_POINT_INFEASIBLE",
}


class _Stack:
    """DAQP's stacked form of one problem structure: ``lower <= [I; A; C] x <= upper``.

    DAQP takes the box first (the leading entries of the bounds, no rows of ``A``),
    then the general rows; equality rows are flagged in ``sense``. Kept per structure
    and refilled in place.
    """

    __slots__ = ("A", "upper", "lower", "sense", "n_eq")

    def __init__(self, p: QPProblem) -> None:
        n, n_eq, n_in = p.n, p.A.shape[0], p.C.shape[0]
        self.n_eq = n_eq
        self.A = np.empty((n_eq + n_in, n))
        self.upper = np.empty(n + n_eq + n_in)
        self.lower = np.empty(n + n_eq + n_in)
        self.sense = np.zeros(n + n_eq + n_in, dtype=np.int32)
        self.sense[n : n + n_eq] = _EQUALITY

    def fill(self, p: QPProblem) -> None:
        if _compiled.ENABLED:
            _kernels.daqp_stack(
                p.A, p.b, p.C, p.l, p.u, p.lb, p.ub, _INF, self.A, self.upper, self.lower
            )
            return
        n, k = p.n, self.n_eq
        A, up, lo = self.A, self.upper, self.lower
        A[:k] = p.A
        A[k:] = p.C
        up[:n], lo[:n] = p.ub, p.lb
        up[n : n + k] = lo[n : n + k] = p.b
        up[n + k :], lo[n + k :] = p.u, p.l
        np.minimum(up, _INF, out=up)
        np.maximum(lo, -_INF, out=lo)


class DaqpSolver:
    """Solve :class:`QPProblem` s exactly with DAQP (dual active set, dense).

    Each solve starts cold, so an answer depends on the problem alone: two instances, or
    one instance after any history, return the same ``x`` for the same matrices. On the
    B1 + Z1 walking QPs it is about twice as fast as the warm-started
    :class:`~wbc_qp.solvers.ProxQPSolver` (``benchmarks/bench_wbc.py`` measures both).
    Every answer is checked like ProxQP's: DAQP must report optimal and the constraint
    violation must be at most ``check_tolerance``; otherwise ``ok=False`` and no ``x``.
    ``H`` must be positive definite (the formulations add a Tikhonov term).

    Args:
        primal_tol: DAQP's primal feasibility tolerance.
        iter_limit: DAQP's iteration limit (active-set changes).
        check_tolerance: accepted constraint violation of a returned solution.
    """

    def __init__(
        self, primal_tol: float = 1e-6, iter_limit: int = 1000, check_tolerance: float = 1e-4
    ) -> None:
        for name, val in (("primal_tol", primal_tol), ("check_tolerance", check_tolerance)):
            if not (np.isfinite(val) and val > 0):
                raise ConfigurationError(f"{name} must be finite and > 0; got {val}")
        if int(iter_limit) < 1:
            raise ConfigurationError(f"iter_limit must be >= 1; got {iter_limit}")
        self.primal_tol = float(primal_tol)
        self.iter_limit = int(iter_limit)
        self.check_tolerance = float(check_tolerance)
        self.cold_retries = 0
        #: DAQP's own report of the last solve: ``setup_time`` and ``solve_time`` [s] (its
        #: set-up of the problem, then the active-set iterations) and ``iterations``
        self.last_info: dict = {}
        self._stacks: dict[tuple, _Stack] = {}

    def reset(self) -> None:
        """Forget the per-structure buffers (there is no warm start to forget)."""
        self._stacks.clear()

    def solve(self, p: QPProblem) -> QPSolution:
        """Solve ``p`` from scratch (checked; see the class doc)."""
        key = (p.n, p.A.shape[0], p.C.shape[0])
        stack = self._stacks.get(key)
        if stack is None:
            stack = self._stacks[key] = _Stack(p)
        stack.fill(p)
        x, _, flag, info = daqp.solve(
            p.H,
            p.g,
            stack.A,
            stack.upper,
            stack.lower,
            stack.sense,
            primal_tol=self.primal_tol,
            iter_limit=self.iter_limit,
        )
        flag = int(flag)
        status = _STATUS.get(flag) or f"DAQP_{flag}"
        self.last_info = info if isinstance(info, dict) else {}
        iters = int(self.last_info.get("iterations", 0))
        if flag != 1:
            return QPSolution(None, False, status, iters, False, float("inf"))
        viol = p.violation(x)  # inf when x has a non-finite entry
        if not viol <= self.check_tolerance:
            return QPSolution(None, False, "INACCURATE", iters, False, viol)
        return QPSolution(x, True, status, iters, False, viol)
