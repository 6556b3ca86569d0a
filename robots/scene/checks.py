"""Argument checks of the scene builders (the general ones are in ``robots.validation``)."""

from __future__ import annotations

import numpy as np


def check_rng(rng: object, name: str = "rng", allow_none: bool = False) -> np.random.Generator:
    """Return ``rng`` if it is a ``numpy.random.Generator`` (or None if allowed), else raise."""
    if (rng is None and allow_none) or isinstance(rng, np.random.Generator):
        return rng
    allowed = "None or a numpy.random.Generator" if allow_none else "a numpy.random.Generator"
    raise ValueError(f"{name} must be {allowed} (np.random.default_rng(seed)); got {rng!r}")
