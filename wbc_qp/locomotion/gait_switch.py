"""Stand or walk by the velocity command: a gait schedule and its switching rule, one owner."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc_qp import _compiled
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks
from wbc_qp.locomotion import _gait_core as core
from wbc_qp.locomotion.gait import Gait
from wbc_qp.locomotion.gait_scheduler import GaitScheduler, GaitSchedulerState


@dataclass(frozen=True)
class GaitSwitchState:
    """Everything a :class:`GaitSwitch` remembers, as a value (:meth:`GaitSwitch.state`)."""

    schedule: GaitSchedulerState
    """The gait schedule's state."""
    idle_time: float
    """Time in [s] since the last moving command."""


class GaitSwitch:
    """Run a :class:`GaitScheduler` that walks while commanded to move and stands when idle.

    The rule, applied by every :meth:`update` before the schedule advances: the command is
    *moving* when ``|v_x|`` or ``|yaw_rate|`` exceeds :attr:`moving_threshold`; a moving
    command requests :attr:`walk` (unless it runs already), and once no moving command has
    come for more than :attr:`idle_duration` the switch requests :attr:`stand`. The
    scheduler makes each change at its next safe moment (see :class:`GaitScheduler`).

    Handing the schedule from one owner to another (a controller and a policy that walks to
    the same clock): :meth:`state` gives a value, :meth:`restore` continues from one and
    :meth:`take_over` from another switch, tick for tick as that one would have gone on.
    """

    def __init__(
        self,
        stand: Gait,
        walk: Gait | None = None,
        *,
        ramp_duration: float = 0.05,
        moving_threshold: float = 0.02,
        idle_duration: float = 0.5,
    ) -> None:
        """Create the switch standing, at time 0.

        Args:
            stand: the gait for standing (usually :meth:`Gait.stand`).
            walk: the gait for moving, over the same legs (e.g. :meth:`Gait.trot`);
                ``None`` never lifts a foot.
            ramp_duration: duration in [s] of the scheduler's contact-force ramps, >= 0.
            moving_threshold: command magnitude above which the robot walks, > 0, in
                [m/s] for ``v_x`` and [rad/s] for ``yaw_rate``.
            idle_duration: time in [s] without a moving command before it stands, >= 0.

        Raises:
            ConfigurationError: naming the argument, if one is not a :class:`Gait`, the two
                gaits share a name or differ in legs, or a number is out of range.
        """
        for name, gait in (("stand", stand), ("walk", walk)):
            if not isinstance(gait, Gait) and not (name == "walk" and gait is None):
                raise ConfigurationError(f"{name} must be a Gait; got {gait!r}")
        if walk is not None and walk.name == stand.name:
            raise ConfigurationError(
                f"walk must have another name than stand's {stand.name!r}; got {walk!r}"
            )
        self._stand, self._walk = stand, walk
        gaits = [stand] if walk is None else [stand, walk]
        self._scheduler = GaitScheduler(gaits, stand, ramp_duration=ramp_duration)
        scheduler = self._scheduler
        #: idle time, threshold, idle duration, walk and stand gaits (:mod:`._gait_core`)
        self._sw = np.array(
            [
                0.0,
                _checks.positive("moving_threshold", moving_threshold),
                _checks.non_negative("idle_duration", idle_duration),
                -1.0 if walk is None else scheduler._number[walk.name],
                scheduler._number[stand.name],
            ]
        )

    # ----------------------------------------------------------------------- state
    @property
    def scheduler(self) -> GaitScheduler:
        """The gait schedule (contact state, phases, force ramps); advance it by :meth:`update`."""
        return self._scheduler

    @property
    def stand(self) -> Gait:
        """The gait it runs when idle."""
        return self._stand

    @property
    def walk(self) -> Gait | None:
        """The gait it runs when moving, or ``None``."""
        return self._walk

    @property
    def moving_threshold(self) -> float:
        """Command magnitude above which the robot walks, [m/s] and [rad/s]."""
        return float(self._sw[core.THRESHOLD])

    @property
    def idle_duration(self) -> float:
        """Time in [s] without a moving command before it stands."""
        return float(self._sw[core.IDLE_DURATION])

    @property
    def idle_time(self) -> float:
        """Time in [s] since the last moving command."""
        return float(self._sw[core.IDLE])

    @property
    def standing(self) -> bool:
        """Whether the stand gait runs with no change pending (the base may be anchored)."""
        s = self._scheduler._s
        return s[core.GAIT] == self._sw[core.STAND] and s[core.PENDING] < 0

    # --------------------------------------------------------------------- control
    def update(self, v_x: float, yaw_rate: float, dt: float) -> None:
        """Apply the rule to the command, then advance the schedule by ``dt``.

        Args:
            v_x: commanded forward velocity in [m/s].
            yaw_rate: commanded yaw rate in [rad/s].
            dt: time step in [s], > 0.

        Raises:
            ConfigurationError: naming the argument, if one is not finite or ``dt`` <= 0.
        """
        if not math.isfinite(v_x):
            raise ConfigurationError(f"v_x must be finite; got {v_x}")
        if not math.isfinite(yaw_rate):
            raise ConfigurationError(f"yaw_rate must be finite; got {yaw_rate}")
        dt = _checks.positive("dt", dt)
        g = self._scheduler
        _compiled.pick(core.switch_update)(
            self._sw, g._s, g._leg, g._par, g._off, g._wait, v_x, yaw_rate, dt
        )

    # ------------------------------------------------------------------ handovers
    def state(self) -> GaitSwitchState:
        """Return the schedule and the idle time as a value (see :meth:`restore`)."""
        return GaitSwitchState(self._scheduler.state(), self.idle_time)

    def restore(self, state: GaitSwitchState) -> None:
        """Continue from ``state``, taken from this switch or one with the same gaits.

        Raises:
            ConfigurationError: if ``state`` is not a :class:`GaitSwitchState`, its idle time
                is negative or not finite, or its schedule does not fit this switch's gaits
                (see :meth:`GaitScheduler.restore`).
        """
        if not isinstance(state, GaitSwitchState):
            raise ConfigurationError(f"state must be a GaitSwitchState; got {state!r}")
        idle_time = _checks.non_negative("state.idle_time", state.idle_time)
        self._scheduler.restore(state.schedule)
        self._sw[core.IDLE] = idle_time

    def take_over(self, other: GaitSwitch) -> None:
        """Continue ``other``'s schedule and idle time (``other`` is left as it is).

        Raises:
            ConfigurationError: if ``other`` is not a :class:`GaitSwitch` or runs other gaits.
        """
        if not isinstance(other, GaitSwitch):
            raise ConfigurationError(f"other must be a GaitSwitch; got {other!r}")
        self.restore(other.state())
