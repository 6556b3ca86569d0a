"""Planar rigid motion: yaw rotations and the exact integral of a constant body twist."""

from __future__ import annotations

import math

import numpy as np


def rotation(yaw: float) -> np.ndarray:
    """Return the (2, 2) rotation by ``yaw`` in [rad] (base-to-world for a base at ``yaw``)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def wrap_angle(angle: float) -> float:
    """Return ``angle`` in [rad] wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def integrate_twist(
    yaw: float, velocity: np.ndarray, yaw_rate: float, duration: float
) -> np.ndarray:
    """Return the world displacement of a base moving at a constant body twist.

    The base starts at ``yaw`` in [rad] and moves for ``duration`` in [s] with the linear
    velocity ``velocity`` in [m/s] (2,), expressed in its own (rotating) frame, and the yaw
    rate ``yaw_rate`` in [rad/s]: it follows a circular arc (a line if the rate is zero).

    Returns:
        The displacement of the base origin in world coordinates in [m], (2,).
    """
    dx, dy = integrate_twist_xy(yaw, float(velocity[0]), float(velocity[1]), yaw_rate, duration)
    return np.array((dx, dy))


def integrate_twist_xy(
    yaw: float, v_x: float, v_y: float, yaw_rate: float, duration: float
) -> tuple[float, float]:
    """:func:`integrate_twist` on scalars: the displacement ``(dx, dy)`` in [m]."""
    angle = yaw_rate * duration
    if abs(angle) < 1e-6:  # series of sin(x)/x and (1 - cos(x))/x, error below 1e-25
        along = duration * (1.0 - angle * angle / 6.0)
        across = duration * (angle / 2.0 - angle**3 / 24.0)
    else:
        along = math.sin(angle) / yaw_rate
        across = (1.0 - math.cos(angle)) / yaw_rate
    bx, by = along * v_x - across * v_y, across * v_x + along * v_y
    c, s = math.cos(yaw), math.sin(yaw)
    return c * bx - s * by, s * bx + c * by
