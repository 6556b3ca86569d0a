"""QPProblem: a quadratic program in ProxQP's form, built separately from solving it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        """Return the largest constraint violation of ``x`` (0 when feasible)."""
        worst = 0.0
        if self.A.shape[0]:
            worst = max(worst, float(np.abs(self.A @ x - self.b).max()))
        if self.C.shape[0]:
            cx = self.C @ x
            worst = max(
                worst,
                float(np.max(self.l - cx, initial=0.0)),
                float(np.max(cx - self.u, initial=0.0)),
            )
        worst = max(
            worst, float(np.max(self.lb - x, initial=0.0)), float(np.max(x - self.ub, initial=0.0))
        )
        return worst

    def objective(self, x: np.ndarray) -> float:
        """Return the objective value at ``x``."""
        return float(0.5 * x @ self.H @ x + self.g @ x)
