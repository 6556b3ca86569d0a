"""A periodic gait: the phase offset of each leg, the period and the duty factor."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks


@dataclass(frozen=True)
class Gait:
    """A periodic gait over named legs (end effectors), each with its own phase offset.

    With the gait clock at phase ``phi`` in [0, 1), leg ``i`` is at its own phase
    ``phi_i = (phi - offsets[i]) mod 1``: in stance for ``phi_i`` in ``[0, duty)`` (touch-down
    at 0) and in swing for ``phi_i`` in ``[duty, 1)`` (lift-off at ``duty``). An offset is
    thus the fraction of the period by which a leg lags the clock; legs with the same
    offset move together. Nothing assumes a number of legs or of joints per leg.
    """

    name: str
    """Name the gait is requested by, e.g. ``"trot"``."""
    period: float
    """Duration of one cycle in [s]; > 0."""
    duty: float
    """Duty factor: the fraction of the cycle each leg spends in stance, in (0, 1]; a duty
    factor of 1 never lifts a foot (standing)."""
    offsets: Mapping[str, float]
    """Phase offset of each leg in [0, 1), keyed by leg name (e.g. its foot frame); stored as
    a read-only mapping in the given order."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigurationError(f"name must be a non-empty string; got {self.name!r}")
        object.__setattr__(self, "period", _checks.positive("period", self.period))
        duty = _checks.finite("duty", self.duty)
        if not 0.0 < duty <= 1.0:
            raise ConfigurationError(f"duty must be in (0, 1]; got {duty}")
        object.__setattr__(self, "duty", duty)
        if not isinstance(self.offsets, Mapping) or not self.offsets:
            raise ConfigurationError(
                f"offsets must be a non-empty mapping leg -> phase; got {self.offsets!r}"
            )
        offsets = {}
        for leg, value in self.offsets.items():
            if not isinstance(leg, str) or not leg:
                raise ConfigurationError(f"offsets keys must be non-empty leg names; got {leg!r}")
            x = _checks.finite(f"offsets[{leg!r}]", value)
            if not 0.0 <= x < 1.0:
                raise ConfigurationError(f"offsets[{leg!r}] must be in [0, 1); got {x}")
            offsets[leg] = x
        object.__setattr__(self, "offsets", MappingProxyType(offsets))

    def __hash__(self) -> int:
        return hash((self.name, self.period, self.duty, tuple(self.offsets.items())))

    @property
    def legs(self) -> tuple[str, ...]:
        """The leg names, in the order of ``offsets``."""
        return tuple(self.offsets)

    @property
    def stance_duration(self) -> float:
        """Duration of one stance in [s] (``duty * period``)."""
        return self.duty * self.period

    @property
    def swing_duration(self) -> float:
        """Duration of one swing in [s] (``(1 - duty) * period``; 0 when standing)."""
        return (1.0 - self.duty) * self.period

    def leg_phase(self, leg: str, phase: float) -> float:
        """Return the phase in [0, 1) of ``leg`` when the gait clock is at ``phase``."""
        return (phase - self.offsets[leg]) % 1.0

    @classmethod
    def from_groups(
        cls, name: str, groups: Sequence[Sequence[str]], period: float, duty: float
    ) -> Gait:
        """Return a gait whose ``k``-th of ``n`` groups of legs has the offset ``k / n``.

        Group ``k`` does what group 0 does ``k / n`` of a period later.

        Args:
            name: the gait's name.
            groups: disjoint groups of leg names; the legs of a group move together.
            period: cycle duration in [s], > 0.
            duty: duty factor in (0, 1].

        Raises:
            ConfigurationError: if a group is empty, a leg appears twice, or a value is invalid.
        """
        if isinstance(groups, str) or not groups:
            raise ConfigurationError(
                f"groups must be a non-empty sequence of leg groups; got {groups!r}"
            )
        offsets: dict[str, float] = {}
        for k, group in enumerate(groups):
            if isinstance(group, str) or not group:
                raise ConfigurationError(
                    f"groups[{k}] must be a non-empty sequence of leg names; got {group!r}"
                )
            for leg in group:
                if leg in offsets:
                    raise ConfigurationError(f"groups must be disjoint; leg {leg!r} appears twice")
                offsets[leg] = k / len(groups)
        return cls(name, period, duty, offsets)

    @classmethod
    def stand(cls, legs: Sequence[str], period: float = 1.0) -> Gait:
        """Return ``"stand"``: every leg in stance all the time (duty factor 1).

        Args:
            legs: the leg names.
            period: cycle duration in [s]; only the gait clock depends on it.
        """
        if isinstance(legs, str):
            raise ConfigurationError(f"legs must be a sequence of leg names; got {legs!r}")
        return cls.from_groups("stand", [legs], period, 1.0)

    @classmethod
    def trot(cls, pairs: Sequence[Sequence[str]], period: float = 0.5, duty: float = 0.6) -> Gait:
        """Return ``"trot"``: two groups of legs in opposite phase (offsets 0 and 0.5).

        Args:
            pairs: the two groups, for a quadruped the diagonal pairs, e.g.
                ``(("FL", "RR"), ("FR", "RL"))``; a hexapod's tripod gait is a trot of
                two triples.
            period: cycle duration in [s], > 0 (0.5 s trotted the B1+Z1).
            duty: duty factor in (0, 1]; above 0.5 all feet share short stance overlaps.
        """
        if isinstance(pairs, str) or len(pairs) != 2:
            raise ConfigurationError(f"pairs must hold exactly two groups of legs; got {pairs!r}")
        return cls.from_groups("trot", pairs, period, duty)

    @classmethod
    def walk(cls, sequence: Sequence[str], period: float = 1.0, duty: float = 0.8) -> Gait:
        """Return ``"walk"``: one leg after the other, evenly spaced over the cycle.

        Args:
            sequence: the legs in footfall order, e.g. ``("RL", "FL", "RR", "FR")``.
            period: cycle duration in [s], > 0.
            duty: duty factor in (0, 1]; above ``1 - 1 / len(sequence)`` at most one foot is
                in the air at a time.
        """
        if isinstance(sequence, str):
            raise ConfigurationError(f"sequence must be a sequence of leg names; got {sequence!r}")
        return cls.from_groups("walk", [[leg] for leg in sequence], period, duty)
