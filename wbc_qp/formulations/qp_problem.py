"""QPProblem: a quadratic program in ProxQP's form, built separately from solving it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc_qp import _compiled, _kernels


@dataclass
class QPProblem:
    """``min 1/2 x^T H x + g^T x`` s.t. ``A x = b``, ``l <= C x <= u``, ``lb <= x <= ub``.

    Infinite bounds are allowed (``np.inf``). ``key`` names the problem's structure (for
    example the set of active contacts), so solvers keep one warm-started problem per key.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    key: tuple = ()

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.H.shape[0]

    def violation(self, x: np.ndarray) -> float:
        """Return the largest constraint violation of ``x`` (inf if ``x`` is not finite)."""
        if _compiled.ENABLED:
            return float(
                _kernels.violation(self.A, self.b, self.C, self.l, self.u, self.lb, self.ub, x)
            )
        if not np.isfinite(x).all():
            return float("inf")
        # ndarray methods rather than np.max(..., initial=...): this runs every tick
        worst = 0.0
        if self.A.shape[0]:
            r = self.A @ x
            r -= self.b
            worst = max(worst, float(np.abs(r, out=r).max()))
        if self.C.shape[0]:
            cx = self.C @ x
            worst = max(worst, float((self.l - cx).max()), float((cx - self.u).max()))
        if x.shape[0]:
            worst = max(worst, float((self.lb - x).max()), float((x - self.ub).max()))
        return worst

    def objective(self, x: np.ndarray) -> float:
        """Return the objective value at ``x``."""
        return float(0.5 * x @ self.H @ x + self.g @ x)
