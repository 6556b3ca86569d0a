"""Argument checks shared by the model and scene builders.

Every public builder validates its arguments with these helpers *before* it builds or
writes anything, so bad input fails fast with a message that names the parameter and
what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np


def check_choice(name: str, value: Any, allowed: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise ``ValueError``."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(
            f"{name} must be one of {', '.join(repr(a) for a in allowed)}; got {value!r}"
        )
    return value


def check_finite(name: str, value: Any) -> np.ndarray:
    """Return ``value`` as a float array if every entry is finite, else raise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite number or array; got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf); got {value!r}")
    return arr


def check_range(name: str, value: Any, low: float, high: float) -> float:
    """Return ``value`` as a float if it is finite and within ``[low, high]``."""
    x = float(check_finite(name, value))
    if not (low <= x <= high):
        raise ValueError(f"{name} must be in [{low}, {high}]; got {x}")
    return x


def check_positive(name: str, value: Any, allow_zero: bool = False) -> float:
    """Return ``value`` as a float if it is finite and > 0 (or >= 0)."""
    x = float(check_finite(name, value))
    if x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {bound}; got {x}")
    return x


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """Return ``value`` as an int if it is an integer within ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer; got {value!r}")
    if value < low or (high is not None and value > high):
        hi = "inf" if high is None else str(high)
        raise ValueError(f"{name} must be an integer in [{low}, {hi}]; got {value}")
    return int(value)


def check_shape(name: str, value: Any, shape: Iterable[int]) -> np.ndarray:
    """Return ``value`` as a finite float array of exactly ``shape``."""
    arr = check_finite(name, value)
    shape = tuple(shape)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}; got {arr.shape}")
    return arr


def check_seed(name: str, value: Any) -> int:
    """Return a seed as a non-negative int (None is not accepted: seeds are explicit)."""
    return check_int(name, value, 0, 2**63 - 1)


def is_close_angle(a: float, b: float, tol: float = 1e-9) -> bool:
    """Return True if two angles in [rad] agree modulo 2 pi."""
    d = (a - b + math.pi) % (2 * math.pi) - math.pi
    return abs(d) <= tol
