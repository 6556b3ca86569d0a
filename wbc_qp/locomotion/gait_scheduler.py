"""Runs a set of named gaits: contact state, phases and contact-force ramps of every leg."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from wbc_qp import _compiled
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks
from wbc_qp.locomotion import _gait_core as core
from wbc_qp.locomotion.gait import Gait

__all__ = ["Gait", "GaitScheduler", "GaitSchedulerState"]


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
        ramp = _checks.non_negative("ramp_duration", ramp_duration)
        self._legs = next(iter(self._gaits.values())).legs
        self._index = {leg: i for i, leg in enumerate(self._legs)}
        order = list(self._gaits.values())
        self._order = order
        self._number = {gait.name: k for k, gait in enumerate(order)}
        #: the state and the per-gait constants, laid out as :mod:`._gait_core` says;
        #: written in place only (a compiled caller holds them)
        self._par = np.array([(g.duty, g.period, _entry_phase(g, ramp)) for g in order])
        self._off = np.array([[g.offsets[leg] for leg in self._legs] for g in order])
        self._wait = np.array([[_first_wait(g, leg, ramp) for leg in self._legs] for g in order])
        self._s = np.zeros(8)
        self._s[[core.PENDING, core.CUTOFF, core.RAMP]] = -1.0, math.inf, ramp
        self._leg = np.zeros((len(self._legs), 6))
        self._leg[:, core.START] = -math.inf
        self._stance: dict[int, tuple[tuple[str, ...], tuple[str, ...]]] = {}
        k = self._number[initial.name]
        _compiled.pick(core.enter)(self._s, self._leg, self._par, self._off, self._wait, k)
        _compiled.pick(core.forces)(self._s, self._leg)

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
        return self._order[int(self._s[core.GAIT])]

    @property
    def pending(self) -> Gait | None:
        """The requested gait not yet switched to, or ``None``."""
        k = int(self._s[core.PENDING])
        return None if k < 0 else self._order[k]

    @property
    def time(self) -> float:
        """Time since construction in [s]."""
        return float(self._s[core.TIME])

    @property
    def ramp_duration(self) -> float:
        """Duration of the force ramps in [s]."""
        return float(self._s[core.RAMP])

    @property
    def phase(self) -> float:
        """Phase in [0, 1) of the running gait's clock (leg ``i`` is at ``phase - offset_i``)."""
        s = self._s
        period = float(self._par[int(s[core.GAIT]), 1])
        return (
            float(s[core.ENTRY_PHASE]) + (float(s[core.TIME]) - float(s[core.ENTRY_TIME])) / period
        ) % 1.0

    # --------------------------------------------------------------------- control
    def update(self, dt: float) -> None:
        """Advance time by ``dt`` in [s] (> 0) and make a pending gait change when allowed.

        Contact changes and gait changes are detected at update instants: keep ``dt`` well
        below the ramp and swing durations (one control tick).
        """
        dt = _checks.positive("dt", dt)
        _compiled.pick(core.update)(self._s, self._leg, self._par, self._off, self._wait, dt)

    def request_gait(self, gait: Gait) -> None:
        """Ask for ``gait``; it starts at the next safe moment (see the class doc).

        Raises:
            ConfigurationError: if ``gait`` is not one of :attr:`gaits` (a name is not a
                gait: look it up with :meth:`gait_named`).
        """
        k = self._number[self._own("gait", gait).name]
        _compiled.pick(core.request)(self._s, self._leg, self._par, self._off, self._wait, k)

    def state(self) -> GaitSchedulerState:
        """Return the schedule's state as a value (see :meth:`restore`)."""
        s, leg = self._s.tolist(), self._leg.tolist()
        starts = {
            name: (None if math.isnan(row[core.START]) else row[core.START])
            for name, row in zip(self._legs, leg, strict=True)
        }
        return GaitSchedulerState(
            time=s[core.TIME],
            gait=self.gait,
            pending=self.pending,
            cutoff=s[core.CUTOFF],
            entry_time=s[core.ENTRY_TIME],
            entry_phase=s[core.ENTRY_PHASE],
            ramp_duration=s[core.RAMP],
            contact_start=MappingProxyType(starts),
            first_liftoff=MappingProxyType(
                {name: row[core.FIRST] for name, row in zip(self._legs, leg, strict=True)}
            ),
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
        if state.ramp_duration != self.ramp_duration:
            raise ConfigurationError(
                f"state.ramp_duration must be this scheduler's {self.ramp_duration}; "
                f"got {state.ramp_duration}"
            )
        legs = set(self._legs)
        for name in ("contact_start", "first_liftoff"):
            if set(getattr(state, name)) != legs:
                raise ConfigurationError(
                    f"state.{name} must hold the legs {list(self._legs)}; "
                    f"got {list(getattr(state, name))}"
                )
        s, leg = self._s, self._leg
        s[core.TIME] = state.time
        s[core.GAIT] = self._number[gait.name]
        s[core.PENDING] = -1 if pending is None else self._number[pending.name]
        s[core.CUTOFF] = state.cutoff
        s[core.ENTRY_TIME], s[core.ENTRY_PHASE] = state.entry_time, state.entry_phase
        for i, name in enumerate(self._legs):
            start = state.contact_start[name]
            leg[i, core.START] = math.nan if start is None else start
            leg[i, core.FIRST] = state.first_liftoff[name]
        _compiled.pick(core.table)(s, leg, self._par, self._off)
        _compiled.pick(core.forces)(s, leg)

    # --------------------------------------------------------------------- queries
    def _row(self, leg: str) -> int:
        i = self._index.get(leg)
        if i is None:
            raise ConfigurationError(f"leg must be one of {list(self._legs)}; got {leg!r}")
        return i

    def in_contact(self, leg: str) -> bool:
        """Return whether ``leg`` is scheduled in contact (stance) now."""
        return bool(self._leg[self._row(leg), core.CONTACT])

    def _split(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        mask = int(self._s[core.MASK])
        split = self._stance.get(mask)
        if split is None:
            legs = self._legs
            split = self._stance[mask] = (
                tuple(leg for i, leg in enumerate(legs) if mask >> i & 1),
                tuple(leg for i, leg in enumerate(legs) if not mask >> i & 1),
            )
        return split

    def stance_legs(self) -> tuple[str, ...]:
        """Return the legs in contact now, in :attr:`legs` order."""
        return self._split()[0]

    def swing_legs(self) -> tuple[str, ...]:
        """Return the legs in swing now, in :attr:`legs` order."""
        return self._split()[1]

    def time_to_liftoff(self, leg: str) -> float:
        """Return the time in [s] until ``leg`` lifts off.

        ``inf`` when no lift-off is scheduled (standing, or a gait change pending); 0 for a
        leg in swing.
        """
        row = self._leg[self._row(leg)]
        if not row[core.CONTACT]:
            return 0.0
        return float(row[core.NEXT] - self._s[core.TIME])

    def time_to_touchdown(self, leg: str) -> float:
        """Return the time in [s] until ``leg``'s swing ends; 0 for a leg in contact."""
        row = self._leg[self._row(leg)]
        if row[core.CONTACT]:
            return 0.0
        return float((1.0 - row[core.PHASE]) * self._par[int(self._s[core.GAIT]), 1])

    def swing_phase(self, leg: str) -> float:
        """Return the progress through the current swing in [0, 1]; 0 for a leg in contact."""
        row = self._leg[self._row(leg)]
        if row[core.CONTACT]:
            return 0.0
        duty = float(self._par[int(self._s[core.GAIT]), 0])
        return min(1.0, max(0.0, (float(row[core.PHASE]) - duty) / (1 - duty)))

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
        return min(1.0, max(0.0, 1.0 - remaining / self.gait.stance_duration))

    def force_scale(self, leg: str) -> float:
        """Return the weight in [0, 1] to multiply ``leg``'s normal-force limit by.

        0 in swing; in contact, a smoothstep (C1) ramp from 0 at touch-down up to 1 after
        :attr:`ramp_duration`, and from 1 down to 0 over the ``ramp_duration`` before
        lift-off (shorter only for a lift-off closer than that to a gait change); the
        smaller of the two when they overlap.
        """
        return float(self._leg[self._row(leg), core.FORCE])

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


def _first_wait(gait: Gait, leg: str, ramp_duration: float) -> float:
    """Periods from entering ``gait`` to ``leg``'s first lift-off, by rule 3 of the class doc.

    A leg at its lift-off instant skips that swing (a full period); ``inf`` for a gait that
    never lifts a foot.
    """
    if gait.duty >= 1.0:
        return math.inf
    wait = (_liftoff_clock_phase(gait, leg) - _entry_phase(gait, ramp_duration)) % 1.0
    if wait < core.EPS or wait > 1.0 - core.EPS:
        wait = 1.0
    return wait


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
        if gaps[k] > gaps[best] + core.EPS:
            best = k
    lead = min(ramp_duration / gait.period, gaps[best])
    return (phases[best] - lead) % 1.0
