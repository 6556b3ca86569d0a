"""Runs a set of named gaits: contact state, phases and contact-force ramps of every leg."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks
from wbc_qp.locomotion.gait import Gait

__all__ = ["Gait", "GaitScheduler", "GaitSchedulerState"]

_EPS = 1e-9  # [s] and phase: tolerance on coinciding instants


@dataclass(frozen=True)
class GaitSchedulerState:
    """Everything a :class:`GaitScheduler` remembers, as a value (:meth:`GaitScheduler.state`).

    :meth:`GaitScheduler.restore` of it continues the schedule exactly where it was taken,
    on the same scheduler or on another one running the same gaits.
    """

    time: float
    """Time since construction in [s]."""
    gait: Gait
    """The gait running."""
    pending: Gait | None
    """The requested gait not yet switched to, or ``None``."""
    cutoff: float
    """Time in [s] from which no swing may begin (``inf`` when nothing is pending)."""
    entry_time: float
    """Time in [s] at which :attr:`gait` started."""
    entry_phase: float
    """Clock phase in [0, 1) at which :attr:`gait` started."""
    ramp_duration: float
    """Duration of the force ramps in [s]."""
    contact_start: Mapping[str, float | None]
    """Per leg, the time in [s] of its last touch-down; ``None`` in swing."""
    first_liftoff: Mapping[str, float]
    """Per leg, the time in [s] of its first lift-off in :attr:`gait` (``inf``: none)."""


class GaitScheduler:
    """Advance a periodic gait in time and answer which legs are in contact and how loaded.

    Gait changes (:meth:`request_gait`) follow one rule, safe for any gait:

    1. From the request at time ``t_r`` on, no swing may *begin* at or after
       ``t_r + ramp_duration``; lift-offs before that (their force ramp has already begun)
       still happen and their swings finish.
    2. The change takes effect at the first :meth:`update` (or at the request itself) at which
       every leg is in contact and no lift-off is left scheduled: at once from ``"stand"``,
       at the next all-feet-down stretch of a trot with duty > 0.5 (the one after, if a
       lift-off is already ramping down), after the last swing touches down otherwise.
    3. The new gait's clock starts so that its first lift-off comes ``ramp_duration`` after
       the change (its force ramp runs complete), or as late as the gait allows when its
       lift-offs are closer together; a leg whose swing would already be under way at that
       phase skips that swing and stays in contact until its next lift-off.

    :meth:`force_scale` therefore stays continuous through gait changes, every lift-off and
    every touch-down. A request made while another is pending replaces its target gait
    (the cut-off of rule 1 stays the first request's); requesting the running gait when
    nothing is pending does nothing.
    """

    def __init__(self, gaits: Sequence[Gait], initial: Gait, ramp_duration: float = 0.05) -> None:
        """Create the scheduler at time 0 running ``initial`` with every leg in contact.

        Args:
            gaits: the gaits it can run, over the same legs, with distinct names.
            initial: the gait to start with, one of ``gaits``.
            ramp_duration: duration in [s] of the force ramps before each lift-off and after
                each touch-down, >= 0 (0: the force limit steps).

        Raises:
            ConfigurationError: if ``gaits`` is empty, holds a non-:class:`Gait`, repeats a name or
                mixes leg sets; if ``initial`` is not one of them; if ``ramp_duration`` is
                negative or not finite.
        """
        if isinstance(gaits, Gait) or not gaits:
            raise ConfigurationError(f"gaits must be a non-empty sequence of Gait; got {gaits!r}")
        self._gaits: dict[str, Gait] = {}
        for gait in gaits:
            if not isinstance(gait, Gait):
                raise ConfigurationError(f"gaits must hold Gait instances; got {gait!r}")
            if gait.name in self._gaits:
                raise ConfigurationError(
                    f"gaits must have distinct names; {gait.name!r} appears twice"
                )
            first = next(iter(self._gaits.values()), gait)
            if set(gait.legs) != set(first.legs):
                raise ConfigurationError(
                    f"gaits must share one set of legs; {gait.name!r} has {list(gait.legs)} "
                    f"but {first.name!r} has {list(first.legs)}"
                )
            self._gaits[gait.name] = gait
        initial = self._own("initial", initial)
        self._ramp = _checks.non_negative("ramp_duration", ramp_duration)
        self._legs = next(iter(self._gaits.values())).legs
        self._time = 0.0
        self._contact_start: dict[str, float | None] = dict.fromkeys(self._legs, -math.inf)
        self._pending: Gait | None = None
        self._cutoff = math.inf
        #: every leg's contact, phase and next lift-off at the current time, gait and
        #: request (:meth:`_table`; None: to compute), and its force scales (None: to
        #: compute; they also depend on the touch-down times)
        self._tab: tuple | None = None
        self._forces: dict[str, float] | None = None
        self._enter(initial)

    # ----------------------------------------------------------------------- state
    @property
    def legs(self) -> tuple[str, ...]:
        """The leg names."""
        return self._legs

    @property
    def gaits(self) -> tuple[Gait, ...]:
        """The gaits it can run."""
        return tuple(self._gaits.values())

    @property
    def gait_names(self) -> tuple[str, ...]:
        """The names of the gaits it can run (for display and serialization)."""
        return tuple(self._gaits)

    def gait_named(self, name: str) -> Gait:
        """Return the gait called ``name`` (to read a serialized gait back).

        Raises:
            ConfigurationError: if ``name`` is not one of :attr:`gait_names`.
        """
        gait = self._gaits.get(name) if isinstance(name, str) else None
        if gait is None:
            raise ConfigurationError(
                f"name must be one of the gait names {list(self._gaits)}; got {name!r}"
            )
        return gait

    @property
    def gait(self) -> Gait:
        """The gait running now."""
        return self._gait

    @property
    def pending(self) -> Gait | None:
        """The requested gait not yet switched to, or ``None``."""
        return self._pending

    @property
    def time(self) -> float:
        """Time since construction in [s]."""
        return self._time

    @property
    def ramp_duration(self) -> float:
        """Duration of the force ramps in [s]."""
        return self._ramp

    @property
    def phase(self) -> float:
        """Phase in [0, 1) of the running gait's clock (leg ``i`` is at ``phase - offset_i``)."""
        return self._clock() % 1.0

    # --------------------------------------------------------------------- control
    def update(self, dt: float) -> None:
        """Advance time by ``dt`` in [s] (> 0) and make a pending gait change when allowed.

        Contact changes and gait changes are detected at update instants: keep ``dt`` well
        below the ramp and swing durations (one control tick).
        """
        dt = _checks.positive("dt", dt)
        before = (self._tab or self._table())[0]
        self._time += dt
        self._tab = self._forces = None
        contact, phase = self._table()[:2]
        start, period = self._contact_start, self._gait.period
        for leg in self._legs:
            if not contact[leg]:
                start[leg] = None
            elif not before[leg] or start[leg] is None:
                # touch-down at the leg's phase 0, phase * period ago
                start[leg] = self._time - phase[leg] * period
        self._switch_if_ready()

    def request_gait(self, gait: Gait) -> None:
        """Ask for ``gait``; it starts at the next safe moment (see the class doc).

        Raises:
            ConfigurationError: if ``gait`` is not one of :attr:`gaits` (a name is not a
                gait: look it up with :meth:`gait_named`).
        """
        gait = self._own("gait", gait)
        if self._pending is None:
            if gait is self._gait:
                return
            self._cutoff = self._time + self._ramp
        self._pending = gait
        self._tab = self._forces = None
        self._switch_if_ready()

    def state(self) -> GaitSchedulerState:
        """Return the schedule's state as a value (see :meth:`restore`)."""
        return GaitSchedulerState(
            time=self._time,
            gait=self._gait,
            pending=self._pending,
            cutoff=self._cutoff,
            entry_time=self._entry_time,
            entry_phase=self._entry_phase,
            ramp_duration=self._ramp,
            contact_start=MappingProxyType(dict(self._contact_start)),
            first_liftoff=MappingProxyType(dict(self._first_liftoff)),
        )

    def restore(self, state: GaitSchedulerState) -> None:
        """Continue from ``state`` (of this scheduler or of one running the same gaits).

        Every later query and :meth:`update` answers as the scheduler ``state`` was taken
        from would have.

        Raises:
            ConfigurationError: if ``state`` is not a :class:`GaitSchedulerState`, holds a
                gait this scheduler does not run, another ramp duration or other legs.
        """
        if not isinstance(state, GaitSchedulerState):
            raise ConfigurationError(f"state must be a GaitSchedulerState; got {state!r}")
        gait = self._own("state.gait", state.gait)
        pending = None if state.pending is None else self._own("state.pending", state.pending)
        if state.ramp_duration != self._ramp:
            raise ConfigurationError(
                f"state.ramp_duration must be this scheduler's {self._ramp}; "
                f"got {state.ramp_duration}"
            )
        legs = set(self._legs)
        for name in ("contact_start", "first_liftoff"):
            if set(getattr(state, name)) != legs:
                raise ConfigurationError(
                    f"state.{name} must hold the legs {list(self._legs)}; "
                    f"got {list(getattr(state, name))}"
                )
        self._time, self._gait, self._pending = state.time, gait, pending
        self._cutoff = state.cutoff
        self._entry_time, self._entry_phase = state.entry_time, state.entry_phase
        self._contact_start = {leg: state.contact_start[leg] for leg in self._legs}
        self._first_liftoff = {leg: state.first_liftoff[leg] for leg in self._legs}
        self._tab = self._forces = None

    # --------------------------------------------------------------------- queries
    def in_contact(self, leg: str) -> bool:
        """Return whether ``leg`` is scheduled in contact (stance) now."""
        known = (self._tab or self._table())[0].get(leg)
        if known is None:
            self._check_leg(leg)
        return known

    def stance_legs(self) -> tuple[str, ...]:
        """Return the legs in contact now, in :attr:`legs` order."""
        return (self._tab or self._table())[3]

    def swing_legs(self) -> tuple[str, ...]:
        """Return the legs in swing now, in :attr:`legs` order."""
        return (self._tab or self._table())[4]

    def time_to_liftoff(self, leg: str) -> float:
        """Return the time in [s] until ``leg`` lifts off.

        ``inf`` when no lift-off is scheduled (standing, or a gait change pending); 0 for a
        leg in swing.
        """
        if not self.in_contact(leg):
            return 0.0
        return self._tab[2][leg] - self._time

    def time_to_touchdown(self, leg: str) -> float:
        """Return the time in [s] until ``leg``'s swing ends; 0 for a leg in contact."""
        if self.in_contact(leg):
            return 0.0
        return (1.0 - self._tab[1][leg]) * self._gait.period

    def swing_phase(self, leg: str) -> float:
        """Return the progress through the current swing in [0, 1]; 0 for a leg in contact."""
        if self.in_contact(leg):
            return 0.0
        duty = self._gait.duty
        return min(1.0, max(0.0, (self._tab[1][leg] - duty) / (1 - duty)))

    def stance_phase(self, leg: str) -> float:
        """Return the progress through the current stance in [0, 1].

        Measured toward the next lift-off, ``1 - time_to_liftoff / stance_duration`` clipped
        to [0, 1]: 0 at touch-down, 1 at lift-off; 0 when no lift-off is scheduled and for a
        leg in swing.
        """
        if not self.in_contact(leg):
            return 0.0
        remaining = self.time_to_liftoff(leg)
        if math.isinf(remaining):
            return 0.0
        return min(1.0, max(0.0, 1.0 - remaining / self._gait.stance_duration))

    def force_scale(self, leg: str) -> float:
        """Return the weight in [0, 1] to multiply ``leg``'s normal-force limit by.

        0 in swing; in contact, a smoothstep (C1) ramp from 0 at touch-down up to 1 after
        :attr:`ramp_duration`, and from 1 down to 0 over the ``ramp_duration`` before
        lift-off (shorter only for a lift-off closer than that to a gait change); the
        smaller of the two when they overlap.
        """
        forces = self._forces
        if forces is None:
            forces = self._forces = self._force_scales()
        known = forces.get(leg)
        if known is None:
            self._check_leg(leg)
        return known

    def _force_scales(self) -> dict[str, float]:
        """:meth:`force_scale` of every leg, in one pass."""
        contact, _, next_liftoff = (self._tab or self._table())[:3]
        ramp, time, entry = self._ramp, self._time, self._entry_time
        forces = {}
        for leg in self._legs:
            if not contact[leg]:
                forces[leg] = 0.0
                continue
            if ramp == 0.0:
                forces[leg] = 1.0
                continue
            start = self._contact_start[leg]
            up = 1.0 if start is None else _smoothstep((time - start) / ramp)
            liftoff = next_liftoff[leg]
            down = 1.0
            if math.isfinite(liftoff):
                window = min(ramp, liftoff - entry)
                down = _smoothstep((liftoff - time) / window) if window > 0 else 0.0
            forces[leg] = min(up, down)
        return forces

    # -------------------------------------------------------------------- internals
    def _own(self, argument: str, gait: Gait) -> Gait:
        """Return this scheduler's own gait equal to ``gait``, else raise naming ``argument``."""
        own = self._gaits.get(gait.name) if isinstance(gait, Gait) else None
        if own is None or (own is not gait and own != gait):
            raise ConfigurationError(
                f"{argument} must be one of the scheduler's gaits {list(self._gaits)} "
                f"(a Gait, not a name); got {gait!r}"
            )
        return own

    def _check_leg(self, leg: str) -> None:
        if leg not in self._first_liftoff:
            raise ConfigurationError(f"leg must be one of {list(self._legs)}; got {leg!r}")

    def _clock(self) -> float:
        return self._entry_phase + (self._time - self._entry_time) / self._gait.period

    def _table(self) -> tuple:
        """Compute every leg's state now, in one pass, and keep it until the next change.

        ``(contact, phase, next_liftoff, stance legs, swing legs)``: per leg whether it is
        in contact, its phase in [0, 1), and for a leg in contact the absolute time of its
        next lift-off (``inf`` if none is scheduled; ``None`` in swing). A leg is in
        contact while the gait never lifts a foot, before its first lift-off in this gait,
        in its stance phase, or in a swing that begins at or after the cut-off of a
        pending change (suppressed); the same lift-off rule suppresses a later lift-off.
        """
        gait = self._gait
        duty, period, offsets = gait.duty, gait.period, gait.offsets
        time = self._time
        clock = self._entry_phase + (time - self._entry_time) / period
        cut = self._cutoff - _EPS if self._pending is not None else math.inf
        contact: dict[str, bool] = {}
        phase: dict[str, float] = {}
        next_liftoff: dict[str, float | None] = {}
        for leg in self._legs:
            phi = phase[leg] = (clock - offsets[leg]) % 1.0
            if duty >= 1.0:
                contact[leg], next_liftoff[leg] = True, math.inf
                continue
            first = self._first_liftoff[leg]
            if time < first or phi < duty:
                liftoff = first if time < first else time + (duty - phi) * period
                contact[leg] = True
                next_liftoff[leg] = math.inf if liftoff >= cut else liftoff
                continue
            # in its swing phase: in contact only if that swing is suppressed, and then
            # every later lift-off is too
            suppressed = time - (phi - duty) * period >= cut
            contact[leg] = suppressed
            next_liftoff[leg] = math.inf if suppressed else None
        legs = self._legs
        tab = self._tab = (
            contact,
            phase,
            next_liftoff,
            tuple(leg for leg in legs if contact[leg]),
            tuple(leg for leg in legs if not contact[leg]),
        )
        return tab

    def _switch_if_ready(self) -> None:
        if self._pending is None:
            return
        contact, _, next_liftoff = (self._tab or self._table())[:3]
        if all(contact[leg] and math.isinf(next_liftoff[leg]) for leg in self._legs):
            gait = self._pending
            self._pending, self._cutoff = None, math.inf
            self._enter(gait)

    def _enter(self, gait: Gait) -> None:
        """Start ``gait`` now (every leg in contact), by rule 3 of the class doc."""
        self._gait, self._entry_time = gait, self._time
        self._tab = self._forces = None
        self._entry_phase = _entry_phase(gait, self._ramp)
        self._first_liftoff = {}
        for leg in self._legs:
            if gait.duty >= 1.0:
                self._first_liftoff[leg] = math.inf
                continue
            wait = (_liftoff_clock_phase(gait, leg) - self._entry_phase) % 1.0
            if wait < _EPS or wait > 1.0 - _EPS:  # at its lift-off instant: skip this swing
                wait = 1.0
            self._first_liftoff[leg] = self._time + wait * gait.period


def _smoothstep(x: float) -> float:
    """Return ``3 x^2 - 2 x^3`` for ``x`` clipped to [0, 1] (zero slope at both ends)."""
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


def _liftoff_clock_phase(gait: Gait, leg: str) -> float:
    """Clock phase in [0, 1) at which ``leg`` lifts off in ``gait`` (duty < 1)."""
    return (gait.duty + gait.offsets[leg]) % 1.0


def _entry_phase(gait: Gait, ramp_duration: float) -> float:
    """Clock phase to start ``gait`` at: its first lift-off ``ramp_duration`` in [s] later.

    Picks the lift-off phase preceded by the longest stretch without lift-off (the earliest
    on ties) and starts ``ramp_duration`` before it, or at the preceding lift-off phase when
    that stretch is shorter; 0 for a gait that never lifts a foot.
    """
    if gait.duty >= 1.0:
        return 0.0
    phases = sorted({_liftoff_clock_phase(gait, leg) for leg in gait.legs})
    gaps = [(phase - phases[k - 1]) % 1.0 or 1.0 for k, phase in enumerate(phases)]
    best = 0
    for k in range(1, len(phases)):
        if gaps[k] > gaps[best] + _EPS:
            best = k
    lead = min(ramp_duration / gait.period, gaps[best])
    return (phases[best] - lead) % 1.0
