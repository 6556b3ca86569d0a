"""The gait schedule's arithmetic on arrays: one source, run compiled or as plain Python.

:class:`~wbc_qp.locomotion.GaitScheduler` and :class:`~wbc_qp.locomotion.GaitSwitch` keep
their state in the small float arrays below and advance it with these functions. Each is
compiled by numba (``_compiled.njit``) and called compiled when the kernels are on; on the
reference path the same source runs as Python (``.py_func``). The walking controller's
compiled tick calls them inline, on the same arrays, so the scheduler it hands out is live.

Layouts (legs in the scheduler's order, gaits in its order):

- ``s`` (8,): time [s], running gait, pending gait (-1: none), cut-off [s] (inf: none),
  entry time [s], entry clock phase, ramp duration [s], stance bit mask (leg ``i`` in
  contact: bit ``i``).
- ``leg`` (n_legs, 6): last touch-down time [s] (NaN: in swing), first lift-off in the
  running gait [s] (inf: none), in contact (0/1), phase in [0, 1), next lift-off [s] (inf:
  none scheduled; NaN: in swing), force scale in [0, 1].
- ``par`` (n_gaits, 3): duty, period [s], entry clock phase. ``off`` (n_gaits, n_legs):
  each leg's phase offset; ``wait`` (n_gaits, n_legs): its first lift-off after entering
  the gait, in periods.
- ``sw`` (5,), a :class:`GaitSwitch`'s: idle time [s], moving threshold, idle duration [s],
  walk gait (-1: none), stand gait.
"""

from __future__ import annotations

import math

import numpy as np

from wbc_qp._compiled import njit

#: [s] and phase: tolerance on coinciding instants
EPS = 1e-9

# s
TIME, GAIT, PENDING, CUTOFF, ENTRY_TIME, ENTRY_PHASE, RAMP, MASK = range(8)
# leg columns
START, FIRST, CONTACT, PHASE, NEXT, FORCE = range(6)
# sw
IDLE, THRESHOLD, IDLE_DURATION, WALK, STAND = range(5)


@njit
def table(s: np.ndarray, leg: np.ndarray, par: np.ndarray, off: np.ndarray) -> None:
    """Every leg's contact, phase and next lift-off now (columns CONTACT, PHASE, NEXT).

    A leg is in contact while the gait never lifts a foot, before its first lift-off in
    this gait, in its stance phase, or in a swing that begins at or after the cut-off of a
    pending change (suppressed); the same lift-off rule suppresses a later lift-off.
    """
    g = int(s[GAIT])
    duty, period = par[g, 0], par[g, 1]
    time = s[TIME]
    clock = s[ENTRY_PHASE] + (time - s[ENTRY_TIME]) / period
    cut = s[CUTOFF] - EPS if s[PENDING] >= 0 else math.inf
    mask = 0
    for i in range(leg.shape[0]):
        phi = (clock - off[g, i]) % 1.0
        leg[i, PHASE] = phi
        if duty >= 1.0:
            contact, nxt = True, math.inf
        else:
            first = leg[i, FIRST]
            if time < first or phi < duty:
                liftoff = first if time < first else time + (duty - phi) * period
                contact = True
                nxt = math.inf if liftoff >= cut else liftoff
            else:
                # in its swing phase: in contact only if that swing is suppressed, and
                # then every later lift-off is too
                contact = time - (phi - duty) * period >= cut
                nxt = math.inf if contact else math.nan
        leg[i, CONTACT] = 1.0 if contact else 0.0
        leg[i, NEXT] = nxt
        if contact:
            mask |= 1 << i
    s[MASK] = mask


@njit
def _smoothstep(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


@njit
def forces(s: np.ndarray, leg: np.ndarray) -> None:
    """Every leg's force scale (column FORCE) from the table and the touch-down times."""
    ramp, time, entry = s[RAMP], s[TIME], s[ENTRY_TIME]
    for i in range(leg.shape[0]):
        if leg[i, CONTACT] == 0.0:
            leg[i, FORCE] = 0.0
            continue
        if ramp == 0.0:
            leg[i, FORCE] = 1.0
            continue
        start = leg[i, START]
        up = 1.0 if math.isnan(start) else _smoothstep((time - start) / ramp)
        liftoff = leg[i, NEXT]
        down = 1.0
        if math.isfinite(liftoff):
            window = min(ramp, liftoff - entry)
            down = _smoothstep((liftoff - time) / window) if window > 0 else 0.0
        leg[i, FORCE] = min(up, down)


@njit
def enter(
    s: np.ndarray, leg: np.ndarray, par: np.ndarray, off: np.ndarray, wait: np.ndarray, g: int
) -> None:
    """Start gait ``g`` now (every leg in contact); the table after it."""
    s[GAIT] = g
    s[ENTRY_TIME] = s[TIME]
    s[ENTRY_PHASE] = par[g, 2]
    for i in range(leg.shape[0]):
        leg[i, FIRST] = math.inf if par[g, 0] >= 1.0 else s[TIME] + wait[g, i] * par[g, 1]
    table(s, leg, par, off)


@njit
def switch_if_ready(
    s: np.ndarray, leg: np.ndarray, par: np.ndarray, off: np.ndarray, wait: np.ndarray
) -> None:
    """Make the pending change if every leg is in contact with no lift-off scheduled."""
    if s[PENDING] < 0:
        return
    for i in range(leg.shape[0]):
        if leg[i, CONTACT] == 0.0 or not math.isinf(leg[i, NEXT]):
            return
    g = int(s[PENDING])
    s[PENDING] = -1.0
    s[CUTOFF] = math.inf
    enter(s, leg, par, off, wait, g)


@njit
def request(
    s: np.ndarray, leg: np.ndarray, par: np.ndarray, off: np.ndarray, wait: np.ndarray, g: int
) -> None:
    """Ask for gait ``g`` (see ``GaitScheduler.request_gait``); table and forces after it."""
    if s[PENDING] < 0:
        if g == int(s[GAIT]):
            return
        s[CUTOFF] = s[TIME] + s[RAMP]
    s[PENDING] = g
    table(s, leg, par, off)
    switch_if_ready(s, leg, par, off, wait)
    forces(s, leg)


@njit
def update(
    s: np.ndarray, leg: np.ndarray, par: np.ndarray, off: np.ndarray, wait: np.ndarray, dt: float
) -> None:
    """Advance time by ``dt`` [s]; touch-down times, a pending change, table and forces."""
    n = leg.shape[0]
    before = np.empty(n)
    for i in range(n):
        before[i] = leg[i, CONTACT]
    s[TIME] += dt
    table(s, leg, par, off)
    time, period = s[TIME], par[int(s[GAIT]), 1]
    for i in range(n):
        if leg[i, CONTACT] == 0.0:
            leg[i, START] = math.nan
        elif before[i] == 0.0 or math.isnan(leg[i, START]):
            # touch-down at the leg's phase 0, phase * period ago
            leg[i, START] = time - leg[i, PHASE] * period
    switch_if_ready(s, leg, par, off, wait)
    forces(s, leg)


@njit
def switch_update(
    sw: np.ndarray,
    s: np.ndarray,
    leg: np.ndarray,
    par: np.ndarray,
    off: np.ndarray,
    wait: np.ndarray,
    v_x: float,
    yaw_rate: float,
    dt: float,
) -> None:
    """``GaitSwitch.update``: the stand/walk rule on the command, then advance by ``dt``."""
    threshold = sw[THRESHOLD]
    moving = abs(v_x) > threshold or abs(yaw_rate) > threshold
    sw[IDLE] = 0.0 if moving else sw[IDLE] + dt
    g, walk, stand = int(s[GAIT]), int(sw[WALK]), int(sw[STAND])
    if moving and walk >= 0 and g != walk:
        request(s, leg, par, off, wait, walk)
    elif sw[IDLE] > sw[IDLE_DURATION] and g != stand:
        request(s, leg, par, off, wait, stand)
    update(s, leg, par, off, wait, dt)
