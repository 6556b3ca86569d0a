"""Quintic polynomials with position, velocity and acceleration given at both ends.

Evaluated with Python floats: for the 1-3 columns of a foot trajectory that is several
times cheaper than numpy's per-call overhead on such small arrays.
"""

from __future__ import annotations

import numpy as np


def _floats(x) -> list[float]:
    return x.tolist() if type(x) is np.ndarray else [float(e) for e in x]


def quintic_columns(
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    end: tuple[np.ndarray, np.ndarray, np.ndarray],
    duration: float,
) -> tuple[tuple[float, ...], ...]:
    """:func:`quintic`'s coefficients per column, as :func:`columns` returns them.

    In Python floats: ~30 numpy calls on (k,) arrays cost ~10x the arithmetic here.
    """
    t = float(duration)
    t2 = t * t
    d3, d4, d5 = 2.0 * t2 * t, 2.0 * t2 * t2, 2.0 * t2 * t2 * t
    cols = []
    for p0, v0, a0, p1, v1, a1 in zip(*map(_floats, (*start, *end)), strict=True):
        h = p1 - p0
        c3 = (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / d3
        c4 = (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2) / d4
        c5 = (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t2) / d5
        cols.append((p0, v0, 0.5 * a0, c3, c4, c5))
    return tuple(cols)


def quintic(
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    end: tuple[np.ndarray, np.ndarray, np.ndarray],
    duration: float,
) -> np.ndarray:
    """Return the coefficients of the quintic joining two (position, velocity, acceleration).

    Args:
        start: position, velocity and acceleration at ``tau = 0``, each (k,).
        end: position, velocity and acceleration at ``tau = duration``, each (k,).
        duration: time between the two ends in [s], > 0.

    Returns:
        ``c`` of shape (6, k) with ``p(tau) = sum_i c[i] tau**i``.
    """
    return np.array(quintic_columns(start, end, duration), dtype=float).reshape(-1, 6).T


def columns(coefficients: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """Return the coefficients per column as tuples of floats (for :func:`evaluate_columns`)."""
    return tuple(tuple(col) for col in np.asarray(coefficients, dtype=float).T.tolist())


def evaluate_columns(
    cols: tuple[tuple[float, ...], ...], tau: float
) -> tuple[list[float], list[float], list[float]]:
    """Return position, velocity and acceleration (lists) of quintic columns at ``tau`` [s]."""
    p, v, a = [], [], []
    for c0, c1, c2, c3, c4, c5 in cols:
        p.append(c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5)))))
        v.append(c1 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5))))
        a.append(2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5)))
    return p, v, a


def evaluate(coefficients: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return position, velocity and acceleration of a quintic at ``tau`` in [s]."""
    p, v, a = evaluate_columns(columns(coefficients), float(tau))
    return np.array(p), np.array(v), np.array(a)
