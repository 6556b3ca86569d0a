"""A swing-foot trajectory from lift-off to the foothold, re-targetable mid-swing."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks, _quintic

_ZERO2 = np.zeros(2)
_ZERO1 = np.zeros(1)


class SwingState(NamedTuple):
    """A point of a swing trajectory, in world coordinates."""

    position: np.ndarray
    """Foot position in [m], (3,)."""
    velocity: np.ndarray
    """Foot velocity in [m/s], (3,)."""
    acceleration: np.ndarray
    """Foot acceleration in [m/s^2], (3,)."""


class _Piecewise:
    """Quintic pieces over time, each valid from its start to the next piece's start."""

    def __init__(self) -> None:
        self.starts: list[float] = []
        self.pieces: list[tuple[tuple[float, ...], ...]] = []
        #: the same as arrays for the compiled evaluation: starts (k,), coefficients
        #: (k, columns, 6)
        self.start_array = np.zeros(0)
        self.coefficient_array = np.zeros((0, 0, 6))

    def add(self, start: float, columns: tuple[tuple[float, ...], ...]) -> None:
        """Add a piece from ``start`` on: per column, the quintic's six coefficients."""
        while self.starts and self.starts[-1] >= start:  # a re-plan replaces later pieces
            self.starts.pop()
            self.pieces.pop()
        self.starts.append(start)
        self.pieces.append(columns)
        self.start_array = np.array(self.starts, dtype=float)
        self.coefficient_array = np.array(self.pieces, dtype=float).reshape(
            len(self.pieces), len(columns), 6
        )

    def evaluate(self, t: float) -> tuple[list[float], list[float], list[float]]:
        starts = self.starts
        k = len(starts) - 1
        while k > 0 and starts[k] > t:
            k -= 1
        return _quintic.evaluate_columns(self.pieces[k], t - starts[k])


class SwingTrajectory:
    """Foot trajectory over one swing of ``duration`` seconds, in world coordinates.

    Horizontally a quintic (minimum-jerk) from the lift-off point to the target with zero
    velocity and acceleration at both ends. Vertically two quintics: up to the apex
    ``max(z_liftoff, z_target) + apex_height`` at mid-swing, then down to the target, with
    zero vertical velocity and acceleration at lift-off, apex and touch-down. The
    trajectory is C2 in time.

    :meth:`retarget` re-plans the rest of the swing from the current position, velocity and
    acceleration, so the trajectory stays C2 through a change of target. A large change
    close to touch-down asks for a large acceleration: freeze the target late in the swing
    (:class:`~wbc_qp.locomotion.FootholdPlanner` does).
    """

    def __init__(
        self,
        start: np.ndarray,
        target: np.ndarray,
        duration: float,
        apex_height: float = 0.08,
    ) -> None:
        """Plan a swing.

        Args:
            start: foot position at lift-off in [m], (3,).
            target: foothold in [m], (3,).
            duration: swing duration in [s], > 0.
            apex_height: height in [m] of the apex above the higher of ``start`` and
                ``target``, >= 0.

        Raises:
            ConfigurationError: naming the argument, if one is malformed or out of range.
        """
        self._start = _checks.vector("start", start, (3,))
        self._target = _checks.vector("target", target, (3,))
        self._duration = _checks.positive("duration", duration)
        self._apex_height = _checks.non_negative("apex_height", apex_height)
        self._horizontal = _Piecewise()
        self._vertical = _Piecewise()
        at_rest = (self._start[:2], _ZERO2, _ZERO2)
        self._plan(0.0, at_rest, (self._start[2:], _ZERO1, _ZERO1))

    @property
    def start(self) -> np.ndarray:
        """Foot position at lift-off in [m], (3,)."""
        return self._start.copy()

    @property
    def target(self) -> np.ndarray:
        """Current foothold in [m], (3,)."""
        return self._target.copy()

    @property
    def duration(self) -> float:
        """Swing duration in [s]."""
        return self._duration

    @property
    def apex_height(self) -> float:
        """Apex height in [m] above the higher of lift-off and target."""
        return self._apex_height

    @property
    def apex(self) -> float:
        """Height in [m] of the apex, reached at mid-swing (unless re-targeted after it)."""
        return max(self._start[2], self._target[2]) + self._apex_height

    def evaluate(self, phase: float) -> SwingState:
        """Return the foot's position, velocity and acceleration at ``phase`` of the swing.

        Args:
            phase: progress through the swing, ``t / duration``; clipped to [0, 1] (before
                lift-off the foot is at the start, after touch-down at the target).

        Raises:
            ConfigurationError: if ``phase`` is not finite.
        """
        t = min(1.0, max(0.0, _checks.finite("phase", phase))) * self._duration
        if _compiled.ENABLED:
            h, z = self._horizontal, self._vertical
            rows = np.empty((3, 3))
            _kernels.swing_eval(
                h.start_array, h.coefficient_array, z.start_array, z.coefficient_array, t, rows
            )
            return SwingState(rows[0], rows[1], rows[2])
        pxy, vxy, axy = self._horizontal.evaluate(t)
        pz, vz, az = self._vertical.evaluate(t)
        rows = np.array((pxy + pz, vxy + vz, axy + az))  # one array, three row views
        return SwingState(rows[0], rows[1], rows[2])

    def retarget(self, target: np.ndarray, phase: float) -> None:
        """Move the foothold to ``target``, re-planning the swing from ``phase`` on.

        The state at ``phase`` is kept (position, velocity, acceleration), so the
        trajectory stays continuous; :meth:`evaluate` before ``phase`` is unchanged. An
        unchanged target changes nothing, so calling this every tick is cheap.

        Args:
            target: the new foothold in [m], (3,).
            phase: the current progress through the swing, in [0, 1).

        Raises:
            ConfigurationError: naming the argument, if ``target`` is malformed or ``phase`` is not
                in [0, 1).
        """
        target = _checks.vector("target", target, (3,))
        phase = _checks.finite("phase", phase)
        if not 0.0 <= phase < 1.0:
            raise ConfigurationError(f"phase must be in [0, 1) to re-target; got {phase}")
        if np.array_equal(target, self._target):
            return
        t = phase * self._duration
        pxy, vxy, axy = self._horizontal.evaluate(t)  # lists of floats
        pz, vz, az = self._vertical.evaluate(t)
        same_height = target[2] == self._target[2]
        self._target = target
        self._plan(t, (pxy, vxy, axy), None if same_height else (pz, vz, az))

    def _plan(self, t: float, horizontal: tuple, vertical: tuple | None) -> None:
        """Plan from the state at time ``t`` in [s] to the target at ``duration``.

        ``vertical`` ``None`` keeps the vertical profile (the target height is unchanged).
        """
        end = self._duration
        self._horizontal.add(
            t, _quintic.quintic_columns(horizontal, (self._target[:2], _ZERO2, _ZERO2), end - t)
        )
        if vertical is None:
            return
        mid = 0.5 * end
        touchdown = (self._target[2:], _ZERO1, _ZERO1)
        if t < mid - 1e-6 * end:
            apex = (np.array([self.apex]), _ZERO1, _ZERO1)
            self._vertical.add(t, _quintic.quintic_columns(vertical, apex, mid - t))
            self._vertical.add(mid, _quintic.quintic_columns(apex, touchdown, end - mid))
        else:
            self._vertical.add(t, _quintic.quintic_columns(vertical, touchdown, end - t))
