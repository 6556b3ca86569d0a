"""ProxQPSolver: persistent, warm-started ProxQP dense problems, checked on every solve."""

from __future__ import annotations

import numpy as np

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.solvers._proxsuite import proxsuite
from wbc_qp.solvers.solution import QPSolution

_INF = 1e20
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_GUESS = proxsuite.proxqp.InitialGuess


def _finite(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Return ``x`` clipped to +-1e20 (ProxQP's infinity), into ``out`` if given."""
    out = np.minimum(x, _INF, out=out)
    return np.maximum(out, -_INF, out=out)


class _Entry:
    """One persistent ProxQP problem and the buffers of its clipped bounds."""

    __slots__ = ("qp", "bounds")

    def __init__(self, qp: proxsuite.proxqp.dense.QP, p: QPProblem) -> None:
        self.qp = qp
        self.bounds = tuple(np.empty_like(x) for x in (p.l, p.u, p.lb, p.ub))


_STATUS_NAMES: dict = {}


def _status_name(status) -> str:
    name = _STATUS_NAMES.get(status)
    if name is None:
        name = _STATUS_NAMES[status] = str(status).split(".")[-1]
    return name


class ProxQPSolver:
    """Solve :class:`QPProblem` s with ProxQP, one persistent problem per structure.

    The structure is ``problem.key`` (e.g. the contact mode) plus the problem's sizes.

    Warm starting from the previous tick makes a solve several times cheaper than a
    one-shot one, but sharing a warm start across contact modes has produced false
    infeasibility right after lift-off, so every ``key`` (contact mode) keeps its own
    problem object. Every answer is checked: the status must be ``PROXQP_SOLVED`` and
    the constraint violation at most ``check_tolerance``; otherwise the problem is
    re-solved cold (fresh object, no initial guess). A failed cold solve returns
    ``ok=False`` - never NaN, never an unchecked ``x``.

    Args:
        eps_abs: ProxQP absolute tolerance.
        max_iter: ProxQP iteration limit (outer iterations).
        check_tolerance: accepted constraint violation of a returned solution.
        max_iter_in: ProxQP inner iterations per outer one. Together with ``max_iter``
            it bounds a solve's time: an infeasible QP has run to 250000 inner
            iterations (3.7 s) at ProxQP's defaults.
    """

    def __init__(
        self,
        eps_abs: float = 1e-6,
        max_iter: int = 1000,
        check_tolerance: float = 1e-4,
        max_iter_in: int = 1500,
    ) -> None:
        if not (np.isfinite(eps_abs) and eps_abs > 0):
            raise ConfigurationError(f"eps_abs must be finite and > 0; got {eps_abs}")
        if not (np.isfinite(check_tolerance) and check_tolerance > 0):
            raise ConfigurationError(
                f"check_tolerance must be finite and > 0; got {check_tolerance}"
            )
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)
        if max_iter_in < 1:
            raise ConfigurationError(f"max_iter_in must be >= 1; got {max_iter_in}")
        self.max_iter_in = int(max_iter_in)
        self.check_tolerance = float(check_tolerance)
        self._qps: dict[tuple, _Entry] = {}
        self.cold_retries = 0

    def reset(self) -> None:
        """Forget every warm start."""
        self._qps.clear()

    def _new(self, p: QPProblem, guess) -> proxsuite.proxqp.dense.QP:
        # The initial guess must be chosen before init(): switching a fresh problem to
        # WARM_START_WITH_PREVIOUS_RESULT before its first solve crashes ProxQP 0.8.
        qp = proxsuite.proxqp.dense.QP(p.n, p.A.shape[0], p.C.shape[0], True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.max_iter_in = self.max_iter_in
        qp.settings.verbose = False
        qp.settings.initial_guess = guess
        qp.init(p.H, p.g, p.A, p.b, p.C, _finite(p.l), _finite(p.u), _finite(p.lb), _finite(p.ub))
        return qp

    def _check(self, p: QPProblem, qp) -> tuple[bool, str, float]:
        status = qp.results.info.status
        x = qp.results.x
        if not np.isfinite(x).all():
            return False, "NON_FINITE", float("inf")
        viol = p.violation(x)
        ok = status == _SOLVED and viol <= self.check_tolerance
        return ok, _status_name(status), viol

    def solve(self, p: QPProblem) -> QPSolution:
        """Solve ``p`` (warm-started from the last solve with the same key)."""
        key = (p.key, p.n, p.A.shape[0], p.C.shape[0])
        entry = self._qps.get(key)
        if entry is None:
            qp = self._new(p, _GUESS.EQUALITY_CONSTRAINED_INITIAL_GUESS)
        else:
            qp = entry.qp
            lo, hi, lb, ub = entry.bounds
            qp.update(
                p.H,
                p.g,
                p.A,
                p.b,
                p.C,
                _finite(p.l, lo),
                _finite(p.u, hi),
                _finite(p.lb, lb),
                _finite(p.ub, ub),
                update_preconditioner=False,
            )
        qp.solve()
        ok, status, viol = self._check(p, qp)
        cold = False
        if not ok:
            cold = True
            self.cold_retries += 1
            qp = self._new(p, _GUESS.NO_INITIAL_GUESS)
            qp.solve()
            ok, status, viol = self._check(p, qp)
        if ok:
            if entry is None or entry.qp is not qp:
                qp.settings.initial_guess = _GUESS.WARM_START_WITH_PREVIOUS_RESULT
                self._qps[key] = _Entry(qp, p)
        else:
            self._qps.pop(key, None)
        return QPSolution(
            qp.results.x.copy() if ok else None, ok, status, int(qp.results.info.iter), cold, viol
        )
