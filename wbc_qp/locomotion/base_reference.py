"""Desired planar base pose integrated from a velocity command, held near the measured base."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks
from wbc_qp.locomotion._planar import integrate_twist_xy, wrap_angle


class BaseTarget(NamedTuple):
    """Desired planar motion of the base, in the world frame."""

    position: np.ndarray
    """Desired base (x, y) in [m], (2,)."""
    yaw: float
    """Desired yaw in [rad], continuous (not wrapped: it winds up with turning)."""
    velocity: np.ndarray
    """Desired base linear velocity (x, y) in [m/s], (2,)."""
    yaw_rate: float
    """Desired yaw rate in [rad/s]."""


class BaseReference:
    """Integrate a base-frame velocity command into a desired world pose, tick by tick.

    Each :meth:`update` clips the command to its ranges, moves the desired pose along the
    exact arc of the (clipped) constant body twist over ``dt``, then pulls the desired
    position back within :attr:`max_position_error` of the measured base (anti-windup: a
    base held back by a push does not build up an ever larger error), and the desired yaw
    within ``max_yaw_error`` of the measured one when that is set.

    Command fields, all in the base frame:

    - ``v_x``: forward velocity in [m/s]; clipped to ``v_x_range`` (default [-0.6, 0.6]).
    - ``v_y``: lateral velocity in [m/s]; clipped to ``v_y_range`` (default [-0.3, 0.3]).
    - ``yaw_rate``: in [rad/s]; clipped to ``yaw_rate_range`` (default [-1.0, 1.0]).

    A non-finite field (NaN, inf) raises ``ConfigurationError`` (a ``ValueError``) naming
    it: a broken command must not be silently turned into a full-speed one.

    Standing, a legged robot anchors its base over its feet instead (a reference that
    follows the measured base would let a reaching arm drag the base until the robot
    tips): :meth:`set_anchor` records where the base stands relative to the feet,
    :meth:`anchor` puts the desired position back there after each :meth:`update`.
    :meth:`take_over` continues another reference's pose and anchor (a handover between
    two controllers of one robot).
    """

    def __init__(
        self,
        *,
        max_position_error: float = 0.10,
        max_yaw_error: float | None = None,
        v_x_range: tuple[float, float] = (-0.6, 0.6),
        v_y_range: tuple[float, float] = (-0.3, 0.3),
        yaw_rate_range: tuple[float, float] = (-1.0, 1.0),
    ) -> None:
        """Create a reference; it starts at the measured pose of the first :meth:`update`.

        Args:
            max_position_error: largest distance in [m] of the desired from the measured
                base (x, y), > 0.
            max_yaw_error: largest |desired - measured| yaw in [rad], > 0; ``None`` does
                not clamp the yaw.
            v_x_range: (low, high) of the forward velocity in [m/s].
            v_y_range: (low, high) of the lateral velocity in [m/s].
            yaw_rate_range: (low, high) of the yaw rate in [rad/s].

        Raises:
            ConfigurationError: naming the argument, if one is out of range or malformed.
        """
        self._max_position_error = _checks.positive("max_position_error", max_position_error)
        self._max_yaw_error = (
            None if max_yaw_error is None else _checks.positive("max_yaw_error", max_yaw_error)
        )
        self._ranges = {
            "v_x": _checks.interval("v_x_range", v_x_range),
            "v_y": _checks.interval("v_y_range", v_y_range),
            "yaw_rate": _checks.interval("yaw_rate_range", yaw_rate_range),
        }
        self._target: BaseTarget | None = None
        self._anchor_offset = np.zeros(2)

    @property
    def max_position_error(self) -> float:
        """Largest distance in [m] of the desired from the measured base position."""
        return self._max_position_error

    @property
    def target(self) -> BaseTarget | None:
        """The latest desired motion, or ``None`` before the first update or reset."""
        return self._target

    def reset(self, position: np.ndarray, yaw: float) -> None:
        """Set the desired pose to ``position`` (x, y[, z]) in [m] and ``yaw`` in [rad], at rest.

        Raises:
            ConfigurationError: naming the argument, if one is malformed or not finite.
        """
        xy = _checks.vector("position", position, (2, 3))[:2]
        self._target = BaseTarget(xy, _checks.finite("yaw", yaw), np.zeros(2), 0.0)

    @property
    def anchor_offset(self) -> np.ndarray:
        """Base (x, y) in [m] relative to the feet centroid, in the heading frame, (2,)."""
        return self._anchor_offset.copy()

    def set_anchor(self, position: np.ndarray, yaw: float, feet: np.ndarray) -> None:
        """Record the base at ``position`` (x, y[, z]) [m] and ``yaw`` [rad] over ``feet``.

        ``feet``: the foot positions (n, 2) or (n, 3) in [m], world frame. :meth:`anchor`
        then keeps this offset from the feet centroid, turned with the desired yaw.

        Raises:
            ConfigurationError: naming the argument, if one is malformed or not finite.
        """
        p = _checks.vector("position", position, (2, 3))
        yaw = _checks.finite("yaw", yaw)
        centroid = np.mean(_feet(feet), axis=0)
        rel = np.zeros(3)
        rel[: p.size] = p
        rel[: centroid.size] -= centroid
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._anchor_offset = (rot.T @ rel)[:2]

    def anchor(self, feet: np.ndarray) -> np.ndarray:
        """Put the desired position over ``feet`` (n, 2) or (n, 3) [m] and return it, (2,).

        The position is the feet centroid plus :attr:`anchor_offset` turned by the desired
        yaw; the reference restarts there at rest (its yaw is kept). Call it after
        :meth:`update`, on the ticks the robot stands.

        Raises:
            ConfigurationError: if ``feet`` is malformed, or before the first update or reset.
        """
        if self._target is None:
            raise ConfigurationError("anchor needs a desired pose: call update or reset first")
        yaw = self._target.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        # in floats: a few feet, where numpy's per-call overhead is most of the cost
        pts = _feet(feet).tolist()
        n = len(pts)
        mx = math.fsum(p[0] for p in pts) / n
        my = math.fsum(p[1] for p in pts) / n
        o0, o1 = self._anchor_offset.tolist()
        xy = np.array((mx + (c * o0 - s * o1), my + (s * o0 + c * o1)))
        self._target = BaseTarget(xy.copy(), yaw, np.zeros(2), 0.0)
        return xy

    def take_over(self, other: BaseReference) -> None:
        """Continue from ``other``'s desired pose (at rest) and anchor offset.

        Raises:
            ConfigurationError: if ``other`` is not a :class:`BaseReference` or has no pose.
        """
        if not isinstance(other, BaseReference) or other.target is None:
            raise ConfigurationError(
                f"other must be a BaseReference with a desired pose; got {other!r}"
            )
        self.reset(other.target.position, other.target.yaw)
        self._anchor_offset = other.anchor_offset

    def clip_command(
        self, v_x: float, yaw_rate: float, v_y: float = 0.0
    ) -> tuple[float, float, float]:
        """Return the command ``(v_x, v_y, yaw_rate)`` clipped to its ranges.

        Raises:
            ConfigurationError: naming the field, if one is not finite.
        """
        r = self._ranges
        vx = _checks.finite("v_x", v_x)
        vy = _checks.finite("v_y", v_y)
        wz = _checks.finite("yaw_rate", yaw_rate)
        return (
            min(r["v_x"][1], max(r["v_x"][0], vx)),
            min(r["v_y"][1], max(r["v_y"][0], vy)),
            min(r["yaw_rate"][1], max(r["yaw_rate"][0], wz)),
        )

    def update(
        self,
        dt: float,
        *,
        v_x: float,
        yaw_rate: float,
        measured_position: np.ndarray,
        measured_yaw: float,
        v_y: float = 0.0,
    ) -> BaseTarget:
        """Advance the desired pose by ``dt`` under the command and return it.

        Args:
            dt: time step in [s], > 0.
            v_x: commanded forward velocity in the base frame in [m/s].
            yaw_rate: commanded yaw rate in [rad/s].
            measured_position: measured base position in the world in [m], (2,) or (3,).
            measured_yaw: measured base yaw in the world in [rad].
            v_y: commanded lateral velocity in the base frame in [m/s].

        Raises:
            ConfigurationError: naming the argument or command field, if one is not finite or
                malformed, or ``dt`` is not positive.
        """
        dt = _checks.positive("dt", dt)
        vx, vy, wz = self.clip_command(v_x, yaw_rate, v_y)
        mx, my = _checks.xy("measured_position", measured_position)
        measured_yaw = _checks.finite("measured_yaw", measured_yaw)
        if self._target is None:
            self.reset(np.array((mx, my)), measured_yaw)
        previous: BaseTarget = self._target  # type: ignore[assignment]
        # scalar arithmetic: a tick's few numbers cost more as numpy arrays
        dx, dy = integrate_twist_xy(previous.yaw, vx, vy, wz, dt)
        x, y = float(previous.position[0]) + dx, float(previous.position[1]) + dy
        yaw = previous.yaw + wz * dt
        ex, ey = x - mx, y - my
        distance = math.hypot(ex, ey)
        if distance > self._max_position_error:
            k = self._max_position_error / distance
            x, y = mx + ex * k, my + ey * k
        if self._max_yaw_error is not None:
            yaw_error = wrap_angle(yaw - measured_yaw)
            if abs(yaw_error) > self._max_yaw_error:
                yaw -= yaw_error - math.copysign(self._max_yaw_error, yaw_error)
        c, s = math.cos(yaw), math.sin(yaw)
        self._target = BaseTarget(
            np.array((x, y)), yaw, np.array((c * vx - s * vy, s * vx + c * vy)), wz
        )
        return self._target


def _feet(feet: np.ndarray) -> np.ndarray:
    """Return ``feet`` as a finite (n, 2) or (n, 3) float array, n >= 1, else raise."""
    arr = np.asarray(feet, dtype=float)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] not in (2, 3):
        raise ConfigurationError(f"feet must have shape (n, 2) or (n, 3); got {arr.shape}")
    if not all(map(math.isfinite, arr.ravel().tolist())):  # cheaper than np.isfinite here
        raise ConfigurationError(f"feet must be finite; got {arr.tolist()}")
    return arr
