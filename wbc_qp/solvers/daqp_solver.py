"""DaqpSolver: DAQP's dual active-set method on dense problems, called directly."""

from __future__ import annotations

import ctypes
import importlib.metadata
import math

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


#: DAQP releases whose C structs the direct call was checked against (others: the wrapper)
_DIRECT_VERSIONS = ("0.11",)


def _quadprog_address() -> int:
    """Return the address of DAQP's C ``daqp_quadprog`` in its Python module, else 0.

    0 as well for a DAQP release other than :data:`_DIRECT_VERSIONS`: a struct laid out
    otherwise could make the call read the wrong memory before any check could tell.
    """
    try:
        version = importlib.metadata.version("daqp")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - odd packaging
        return 0
    if ".".join(version.split(".")[:2]) not in _DIRECT_VERSIONS:
        return 0
    try:
        return int(ctypes.cast(ctypes.CDLL(daqp.__file__).daqp_quadprog, ctypes.c_void_p).value)
    except (OSError, AttributeError, TypeError):  # pragma: no cover - another packaging
        return 0


#: 1 when the direct C call gave daqp.solve's answers on a test problem, 0 when it did not
#: (or cannot run), None before the check (made on first use)
_DIRECT: int | None = None


def _direct_ok() -> bool:
    """Check once per process that the direct call answers as ``daqp.solve`` does."""
    global _DIRECT
    if _DIRECT is None:
        _DIRECT = 0
        address = _quadprog_address() if _kernels._PACKABLE else 0
        if address:
            rng = np.random.default_rng(0)
            n = 6
            L = rng.normal(size=(n, n))
            p = QPProblem(
                H=L @ L.T + n * np.eye(n),
                g=rng.normal(size=n),
                A=rng.normal(size=(1, n)),
                b=np.array([0.3]),
                C=rng.normal(size=(3, n)),
                l=np.full(3, -np.inf),
                u=np.full(3, -0.1),
                lb=np.full(n, -1.0),
                ub=np.full(n, 0.2),
            )
            stack = _Stack(p)
            stack.fill(p)
            x_ref, _, flag_ref, info = daqp.solve(
                p.H, p.g, stack.A, stack.upper, stack.lower, stack.sense
            )
            x = np.zeros(n)
            # the call as it is, no equality elimination: DAQP's answer to the bit
            _kernels.daqp_direct(
                address, stack.prob, stack.res, p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb,
                p.ub, _INF, stack.A, stack.upper, stack.lower, stack.sense, _NO_E, _NO_EI, x,
            )  # fmt: skip
            words = stack.res.view(np.int32)
            if (
                int(flag_ref) == int(words[8]) == 1
                and int(info["iterations"]) == int(words[9])
                and np.array_equal(x, x_ref)
            ):
                _DIRECT = address
    return bool(_DIRECT)


#: the direct call's empty workspace: no equality elimination
_NO_E = np.zeros(0)
_NO_EI = np.zeros(0, dtype=np.int32)


class _Stack:
    """DAQP's stacked form of one problem structure: ``lower <= [I; A; C] x <= upper``.

    DAQP takes the box first (the leading entries of the bounds, no rows of ``A``),
    then the general rows; equality rows are flagged in ``sense``. Kept per structure
    and refilled in place. With ``eliminate``, also the direct call's workspace for
    eliminating the equality rows first (``_kernels.eq_reduce``).
    """

    __slots__ = (
        "A",
        "upper",
        "lower",
        "sense",
        "n_eq",
        "prob",
        "res",
        "words",
        "word_view",
        "packed",
        "E",
        "Ei",
    )

    def __init__(self, p: QPProblem, eliminate: bool = False) -> None:
        n, n_eq, n_in = p.n, p.A.shape[0], p.C.shape[0]
        self.n_eq = n_eq
        floats, ints = _kernels.eq_workspace_sizes(n, n_eq, n_in) if eliminate else (0, 0)
        self.E = np.zeros(floats)
        self.Ei = np.zeros(ints, dtype=np.int32)
        self.A = np.empty((n_eq + n_in, n))
        self.upper = np.empty(n + n_eq + n_in)
        self.lower = np.empty(n + n_eq + n_in)
        self.sense = np.zeros(n + n_eq + n_in, dtype=np.int32)
        self.sense[n : n + n_eq] = _EQUALITY
        #: DAQP's problem and result structs as raw memory, for the direct C call
        # (room beyond the fields used: DAQP writes its whole result struct)
        self.prob = np.zeros(32, dtype=np.int64)
        self.res = np.zeros(32, dtype=np.int64)
        self.words = self.res.view(np.int32)
        #: the same int32 words as a memoryview: an index gives a Python int directly
        self.word_view = memoryview(self.words)
        #: the direct call's arguments as one table (``_kernels.PackedTable``)
        self.packed = _kernels.PackedTable(
            _kernels.DAQP_DIRECT_SPEC if _kernels._PACKABLE else None
        )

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

    With the compiled kernels on and DAQP's default settings (``primal_tol`` 1e-6,
    ``iter_limit`` 1000) the problem is stacked, solved by DAQP's C ``daqp_quadprog`` and
    checked in one kernel, without the Python wrapper (~15 us less per solve on the B1+Z1
    walking QPs); the direct call is used only with a DAQP release it was checked against
    (0.11) and after it gave ``daqp.solve``'s answer, to the bit, on a test problem in
    this process.

    On that direct call the equality rows are eliminated before DAQP sees the problem
    (``eliminate_equalities``): Gauss-Jordan elimination (threshold pivoting, the
    sparsest rows first) expresses as many variables as there are equalities through the
    others, and DAQP solves the remaining inequality-only problem (on the walking QPs 19
    unknowns instead of 31 or 37 with 12 or 18 equality rows). The elimination replaces
    the stacking of the whole problem; in the walking controller's loop the tick is ~20
    us faster with it (``benchmarks/bench_wbc.py --baseline`` against the code before
    it), on recorded QPs solved one by one about as fast as without. The answer is the
    same QP's, to round-off (the tests compare it with DAQP's on the full problem); a
    rank-deficient ``A`` goes to DAQP unreduced.

    Args:
        primal_tol: DAQP's primal feasibility tolerance.
        iter_limit: DAQP's iteration limit (active-set changes).
        check_tolerance: accepted constraint violation of a returned solution.
        eliminate_equalities: eliminate the equality rows on the direct call (above; fixed
            for the solver's life).
    """

    def __init__(
        self,
        primal_tol: float = 1e-6,
        iter_limit: int = 1000,
        check_tolerance: float = 1e-4,
        eliminate_equalities: bool = True,
    ) -> None:
        for name, val in (("primal_tol", primal_tol), ("check_tolerance", check_tolerance)):
            if not (np.isfinite(val) and val > 0):
                raise ConfigurationError(f"{name} must be finite and > 0; got {val}")
        if int(iter_limit) < 1:
            raise ConfigurationError(f"iter_limit must be >= 1; got {iter_limit}")
        self.primal_tol = float(primal_tol)
        self.iter_limit = int(iter_limit)
        self.check_tolerance = float(check_tolerance)
        self._eliminate = bool(eliminate_equalities)
        self.cold_retries = 0
        #: DAQP's own report of the last solve: ``iterations``, and through its Python
        #: wrapper (the direct C call leaves them out) ``setup_time`` and ``solve_time``
        #: [s] (its set-up of the problem, then the active-set iterations)
        self.last_info: dict = {}
        self._stacks: dict[tuple, _Stack] = {}

    @property
    def eliminate_equalities(self) -> bool:
        """Whether the direct call eliminates the equality rows (fixed at construction)."""
        return self._eliminate

    def reset(self) -> None:
        """Forget the per-structure buffers (there is no warm start to forget)."""
        self._stacks.clear()

    def _direct(self, p: QPProblem) -> bool:
        """Whether ``p`` is solved by the direct C call (see the class doc)."""
        return (
            _compiled.ENABLED
            and self.primal_tol == 1e-6
            and self.iter_limit == 1000
            and p.H.flags.c_contiguous
            and _direct_ok()
        )

    @staticmethod
    def _direct_table(stack: _Stack, p: QPProblem) -> np.ndarray | None:
        """``daqp_direct_packed``'s table for ``p`` and its stack (None: they do not pack)."""
        return stack.packed.get(
            (_DIRECT, stack.prob, stack.res, p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb,
             p.ub, stack.A, stack.upper, stack.lower, stack.sense, stack.E, stack.Ei)
        )  # fmt: skip

    def _direct_lane(self, p: QPProblem) -> tuple[_Stack, np.ndarray] | None:
        """Return the stack and packed table a caller's kernel solves ``p`` with, or None.

        For a caller that runs ``daqp_direct_packed`` inside its own kernel (``_kernels.
        arm_tick``) and hands the answer to :meth:`_direct_result`: the same numbers as
        :meth:`solve`. None when :meth:`solve` would not take the direct call or the
        problem's arrays do not pack.
        """
        stack = self._stacks.get((p.n, p.A.shape[0], p.C.shape[0]))
        if stack is None or not self._direct(p):
            return None
        table = self._direct_table(stack, p)
        return None if table is None else (stack, table)

    def _direct_result(self, stack: _Stack, x: np.ndarray, viol: float) -> QPSolution:
        """Return the checked :class:`QPSolution` of a direct call's answer ``x`` (see solve)."""
        words = stack.word_view
        flag, iters = words[8], words[9]
        self.last_info = {"iterations": iters}
        if flag != 1:
            return QPSolution(
                None, False, _STATUS.get(flag) or f"DAQP_{flag}", iters, False, math.inf
            )
        if not viol <= self.check_tolerance:
            return QPSolution(None, False, "INACCURATE", iters, False, viol)
        return QPSolution(x, True, "SOLVED", iters, False, viol)

    def solve(self, p: QPProblem) -> QPSolution:
        """Solve ``p`` from scratch (checked; see the class doc)."""
        key = (p.n, p.A.shape[0], p.C.shape[0])
        stack = self._stacks.get(key)
        if stack is None:
            stack = self._stacks[key] = _Stack(p, self._eliminate)
        if self._direct(p):
            x = np.empty(p.n)
            # the problem's arrays (a formulation's buffers, the same every tick) and the
            # stack's as one table of addresses; copies every solve go one by one
            table = self._direct_table(stack, p)
            if table is not None:
                viol = _kernels.daqp_direct_packed(table, _INF, x)
            else:
                viol = _kernels.daqp_direct(
                    _DIRECT, stack.prob, stack.res, p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb,
                    p.ub, _INF, stack.A, stack.upper, stack.lower, stack.sense, stack.E,
                    stack.Ei, x,
                )  # fmt: skip
            return self._direct_result(stack, x, viol)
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
