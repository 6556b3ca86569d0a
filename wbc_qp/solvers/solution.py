"""QPSolution: what a solver returns, always checked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(slots=True)
class QPSolution:
    """Result of one QP solve.

    Attributes:
        x: the solution, or None when ``ok`` is False.
        ok: True only when the solver reported success *and* the solution passed the
            library's own feasibility check.
        status: solver status string (e.g. ``"PROXQP_SOLVED"``, ``"PRIMAL_INFEASIBLE"``).
        iterations: solver iterations (0 if unknown).
        cold_retry: whether a cold re-solve was needed after the warm start failed.
        violation: largest constraint violation of the returned ``x``.
    """

    x: np.ndarray | None
    ok: bool
    status: str
    iterations: int = 0
    cold_retry: bool = False
    violation: float = float("nan")
