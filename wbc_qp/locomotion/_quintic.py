"""Quintic polynomials with position, velocity and acceleration given at both ends."""

from __future__ import annotations

import numpy as np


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
    p0, v0, a0 = (np.asarray(x, dtype=float) for x in start)
    p1, v1, a1 = (np.asarray(x, dtype=float) for x in end)
    t = duration
    h = p1 - p0
    c3 = (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t * t) / (2.0 * t**3)
    c4 = (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t * t) / (2.0 * t**4)
    c5 = (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t * t) / (2.0 * t**5)
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5])


def evaluate(coefficients: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return position, velocity and acceleration of a quintic at ``tau`` in [s]."""
    c = coefficients
    powers = tau ** np.arange(6)
    position = powers @ c
    velocity = (np.arange(1, 6) * powers[:5]) @ c[1:]
    acceleration = (np.array([2.0, 6.0, 12.0, 20.0]) * powers[:4]) @ c[2:]
    return position, velocity, acceleration
