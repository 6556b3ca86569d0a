"""Registry of low-level backends: name -> class, and ``make_lowlevel``."""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from hlc.lowlevel.base import LowLevel

#: Backend name -> class. ``rl`` and ``qp+rl`` register here when they exist.
LOWLEVELS: dict[str, type[LowLevel]] = {}

_T = TypeVar("_T")


def register(cls: _T) -> _T:
    """Class decorator: add a :class:`LowLevel` subclass under its ``name``."""
    name = cls.name  # type: ignore[attr-defined]
    if name in LOWLEVELS and LOWLEVELS[name] is not cls:
        raise ValueError(f"low level {name!r} is already registered")
    LOWLEVELS[name] = cls  # type: ignore[assignment]
    return cls


def make_lowlevel(name: str, **cfg) -> LowLevel:
    """Return a new backend ``name`` built with keyword settings ``cfg``.

    Raises:
        ValueError: ``name`` is not registered (the message lists the allowed names).
    """
    if name not in LOWLEVELS:
        raise ValueError(f"unknown low level {name!r}; allowed: {sorted(LOWLEVELS)}")
    return LOWLEVELS[name](**cfg)
