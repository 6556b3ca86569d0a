"""Argument checks for the locomotion classes: each names the parameter it rejects."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wbc_qp.exceptions import ConfigurationError


def finite(name: str, value: Any) -> float:
    """Return ``value`` as a float if it is a finite real number, else raise."""
    if type(value) is float and math.isfinite(value):
        return value  # the common case
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a finite number; got {value!r}") from exc
    if not math.isfinite(x):
        raise ConfigurationError(f"{name} must be finite; got {x}")
    return x


def positive(name: str, value: Any) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ``ConfigurationError``."""
    x = finite(name, value)
    if x <= 0.0:
        raise ConfigurationError(f"{name} must be > 0; got {x}")
    return x


def non_negative(name: str, value: Any) -> float:
    """Return ``value`` as a float if it is finite and >= 0, else raise ``ConfigurationError``."""
    x = finite(name, value)
    if x < 0.0:
        raise ConfigurationError(f"{name} must be >= 0; got {x}")
    return x


def vector(name: str, value: Any, sizes: tuple[int, ...]) -> np.ndarray:
    """Return ``value`` as a finite float vector whose length is one of ``sizes``."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 1
        and value.shape[0] in sizes
        and all(map(math.isfinite, value.tolist()))
    ):  # the common case, checked without numpy's per-call overhead
        return value.copy()
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a vector of numbers; got {value!r}") from exc
    if arr.ndim != 1 or arr.shape[0] not in sizes:
        shapes = " or ".join(f"({n},)" for n in sizes)
        raise ConfigurationError(f"{name} must have shape {shapes}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite; got {arr.tolist()}")
    return arr


def xy(name: str, value: Any) -> tuple[float, float]:
    """Return the first two entries of a finite (2,) or (3,) vector as floats, else raise."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape in _XY_SHAPES:
        vals = value.tolist()  # the common case without numpy's per-call overhead
        if all(map(math.isfinite, vals)):
            return vals[0], vals[1]
    arr = vector(name, value, (2, 3))
    return float(arr[0]), float(arr[1])


_XY_SHAPES = ((2,), (3,))


def interval(name: str, value: Any) -> tuple[float, float]:
    """Return ``value`` as a finite ``(low, high)`` pair with ``low <= high``."""
    try:
        low, high = value
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a (low, high) pair; got {value!r}") from exc
    low, high = finite(f"{name}[0]", low), finite(f"{name}[1]", high)
    if low > high:
        raise ConfigurationError(f"{name} must have low <= high; got ({low}, {high})")
    return low, high
