"""Binomial confidence intervals for success rates."""

from __future__ import annotations

import math


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a success rate (95 % for the default ``z``).

    Args:
        successes: number of successes, in [0, n].
        n: number of trials, >= 0 (n = 0 gives the uninformative (0, 1)).
        z: standard-normal quantile of the two-sided level.

    Returns:
        (low, high), both in [0, 1].
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n] and n >= 0; got {successes}, {n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at 0 or n successes one bound is the rate itself (exactly, not to rounding: a report's
    # error bar ``high - rate`` would come out slightly negative)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high
