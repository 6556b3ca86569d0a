"""The walking controller's locomotion reference in one compiled tick, on arrays.

:meth:`LeggedManipulatorController.compute` spends most of a tick, outside the QP, on
small objects: the gait switch, the base reference, the command frame, the footholds, the
swing curves and the EE target, each a few microseconds of interpreter per call. This
module does the same arithmetic as those classes, in the same order, in one numba kernel
(:func:`walk_tick`) over arrays. The classes stay the reference path it is tested against
(``tests/wbc_qp/test_compiled.py``: the two paths' QPs and torques agree to 1e-6 in closed
loop) and the public objects: the gait schedule is advanced on the scheduler's own arrays
(:mod:`._gait_core`); the base reference's and command frame's few numbers are copied in
and out around each tick, so the objects the controller hands out stay current.

Layouts (legs in the controller's order):

- ``bf`` (17,): base reference x, y [m], yaw [rad], velocity x, y [m/s], yaw rate
  [rad/s], has-a-pose (0/1), anchor offset x, y [m]; command frame x, y, yaw, ground
  [m]; walking last tick (0/1); the command (v_x, yaw rate) and gait time [s] of the
  last foothold re-plan.
- ``prm`` (23,): see the ``P_*`` indices.
- swing per leg: ``swm`` (n, 14) (active, lift-off point (3), target (3), frozen foothold
  flag and point (3), duration [s], vertical pieces, apex height [m]); ``swh`` (n, 13):
  the horizontal piece (start [s], x and y quintic coefficients); ``swv`` (n, 2, 7): up to
  two vertical pieces (start [s], z coefficients).
"""

from __future__ import annotations

import math

import numpy as np

from wbc_qp import _kernels
from wbc_qp._compiled import njit
from wbc_qp._kernels import ee_step, horner
from wbc_qp.locomotion import _gait_core as gc
from wbc_qp.locomotion import _planar

# bf
B_X, B_Y, B_YAW, B_VX, B_VY, B_WZ, B_HAS, B_OX, B_OY = range(9)
F_X, F_Y, F_YAW, F_GROUND, WALKING, PLAN_VX, PLAN_WZ, PLAN_AT = range(9, 17)
BF_SIZE = 17
# prm
(
    P_DT,
    P_MAX_POS,
    P_MAX_YAW,
    P_VX_LO,
    P_VX_HI,
    P_VY_LO,
    P_VY_HI,
    P_WZ_LO,
    P_WZ_HI,
    P_FRAME_DIST,
    P_FRAME_YAW,
    P_BASE_Z,
    P_REPLAN,
    P_SWING_H,
    P_KV,
    P_MAX_STEP,
    P_GROUND,
    P_FOOT_H,
    P_FREEZE,
    P_EE_MAX_P,
    P_EE_MAX_R,
    P_KI,
    P_KI_LIMIT,
) = range(23)
PRM_SIZE = 23
# swm
S_ACTIVE, S_START, S_TARGET, S_FROZEN, S_FROZEN_P, S_DURATION, S_NV, S_APEX = (
    0,
    1,
    4,
    7,
    8,
    11,
    12,
    13,
)
SWM_SIZE = 14


#: ``_planar.integrate_twist_xy`` (the world displacement of a constant body twist),
#: its own source compiled
integrate_twist_xy = njit(_planar.integrate_twist_xy)


@njit
def _quintic(
    p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, t: float, out: np.ndarray
) -> None:
    """``_quintic.quintic_columns`` for one column, into ``out`` (6,)."""
    t2 = t * t
    d3, d4, d5 = 2.0 * t2 * t, 2.0 * t2 * t2, 2.0 * t2 * t2 * t
    h = p1 - p0
    out[0], out[1], out[2] = p0, v0, 0.5 * a0
    out[3] = (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / d3
    out[4] = (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2) / d4
    out[5] = (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t2) / d5


@njit
def _swing_eval(
    swm: np.ndarray, swh: np.ndarray, swv: np.ndarray, i: int, t: float, out: np.ndarray
):
    """Leg ``i``'s swing at time ``t`` [s]: rows position, velocity, acceleration of ``out``."""
    tau = t - swh[i, 0]
    out[0, 0], out[1, 0], out[2, 0] = horner(swh[i, 1:7], tau)
    out[0, 1], out[1, 1], out[2, 1] = horner(swh[i, 7:13], tau)
    k = int(swm[i, S_NV]) - 1
    while k > 0 and swv[i, k, 0] > t:
        k -= 1
    out[0, 2], out[1, 2], out[2, 2] = horner(swv[i, k, 1:7], t - swv[i, k, 0])


@njit
def _swing_plan(
    swm: np.ndarray,
    swh: np.ndarray,
    swv: np.ndarray,
    i: int,
    t: float,
    state: np.ndarray,
    vertical: bool,
) -> None:
    """``SwingTrajectory._plan`` from the state (3, 3) at ``t`` [s] to the target."""
    end = swm[i, S_DURATION]
    tx, ty, tz = swm[i, S_TARGET], swm[i, S_TARGET + 1], swm[i, S_TARGET + 2]
    swh[i, 0] = t
    _quintic(state[0, 0], state[1, 0], state[2, 0], tx, 0.0, 0.0, end - t, swh[i, 1:7])
    _quintic(state[0, 1], state[1, 1], state[2, 1], ty, 0.0, 0.0, end - t, swh[i, 7:13])
    if not vertical:
        return
    mid = 0.5 * end
    # the pieces from t on replace the later ones; the earlier ones are past
    if t < mid - 1e-6 * end:
        apex = max(swm[i, S_START + 2], tz) + swm[i, S_APEX]
        swv[i, 0, 0] = t
        _quintic(state[0, 2], state[1, 2], state[2, 2], apex, 0.0, 0.0, mid - t, swv[i, 0, 1:7])
        swv[i, 1, 0] = mid
        _quintic(apex, 0.0, 0.0, tz, 0.0, 0.0, end - mid, swv[i, 1, 1:7])
        swm[i, S_NV] = 2
    else:
        swv[i, 0, 0] = t
        _quintic(state[0, 2], state[1, 2], state[2, 2], tz, 0.0, 0.0, end - t, swv[i, 0, 1:7])
        swm[i, S_NV] = 1


@njit
def _foothold(
    prm: np.ndarray,
    hips: np.ndarray,
    i: int,
    px: float,
    py: float,
    yaw: float,
    vx: float,
    vy: float,
    cx: float,
    w_cmd: float,
    t_td: float,
    t_st: float,
    out: np.ndarray,
) -> None:
    """``FootholdPlanner.plan``'s position for leg ``i`` (command v_y = 0), into ``out``."""
    ox, oy = hips[i, 0], hips[i, 1]
    dx, dy = integrate_twist_xy(yaw, cx, 0.0, w_cmd, t_td)
    c, s = math.cos(yaw + w_cmd * t_td), math.sin(yaw + w_cmd * t_td)
    hx, hy = px + dx + (c * ox - s * oy), py + dy + (s * ox + c * oy)
    t = t_td + 0.5 * t_st
    dx, dy = integrate_twist_xy(yaw, cx, 0.0, w_cmd, t)
    c, s = math.cos(yaw + w_cmd * t), math.sin(yaw + w_cmd * t)
    mx, my = px + dx + (c * ox - s * oy), py + dy + (s * ox + c * oy)
    c, s = math.cos(yaw), math.sin(yaw)
    k = prm[P_KV]
    sx = mx - hx + k * (vx - (c * cx - s * 0.0))
    sy = my - hy + k * (vy - (s * cx + c * 0.0))
    length = math.hypot(sx, sy)
    max_step = prm[P_MAX_STEP]
    if length > max_step:
        sx, sy = sx * (max_step / length), sy * (max_step / length)
    out[0], out[1], out[2] = hx + sx, hy + sy, prm[P_GROUND] + prm[P_FOOT_H]


@njit
def walk_tick(
    sw: np.ndarray,
    s: np.ndarray,
    leg: np.ndarray,
    par: np.ndarray,
    off: np.ndarray,
    wait: np.ndarray,
    bf: np.ndarray,
    prm: np.ndarray,
    hips: np.ndarray,
    foot_fids: np.ndarray,
    swm: np.ndarray,
    swh: np.ndarray,
    swv: np.ndarray,
    foot_p: np.ndarray,
    foot_v: np.ndarray,
    foot_a: np.ndarray,
    base_R: np.ndarray,
    base_p: np.ndarray,
    base_v: np.ndarray,
    reach: np.ndarray,
    ref_p: np.ndarray,
    ref_R: np.ndarray,
    integral: np.ndarray,
    target_p: np.ndarray,
    target_R: np.ndarray,
    target_v: np.ndarray,
    target_a: np.ndarray,
    goal: np.ndarray,
    goal_p: np.ndarray,
    goal_R: np.ndarray,
    base_fid: int,
    ee_fid: int,
    poses: np.ndarray,
    J_base: np.ndarray,
    v: np.ndarray,
    rel_p: np.ndarray,
    rel_R: np.ndarray,
    v_x: float,
    yaw_rate: float,
) -> int:
    """One tick of the locomotion reference; returns flags, the stance mask among them.

    Bit 0: walking, bit 1: the EE target projected, bits 2 on: the stance mask after the
    tick (``s[MASK]``, leg ``i`` at bit ``2 + i``).

    In :meth:`LeggedManipulatorController.compute`'s order: the gait switch, the base
    reference (anchored over the feet while standing), the command frame, the base task's
    target, the swing feet (footholds, swing curves) and the EE target. Writes the base
    target (``base_R``, ``base_p``, ``base_v``), each swing leg's foot target rows in
    ``foot_p``/``foot_v``/``foot_a``, the EE target (``_kernels.ee_step``'s outputs) and
    the world goal again into ``goal_p``, ``goal_R``.
    """
    dt = prm[P_DT]
    gc.switch_update(sw, s, leg, par, off, wait, v_x, yaw_rate, dt)
    # measured base
    mx, my = poses[base_fid, 9], poses[base_fid, 10]
    yaw = math.atan2(poses[base_fid, 1], poses[base_fid, 0])
    # base reference (BaseReference.update)
    vx = min(prm[P_VX_HI], max(prm[P_VX_LO], v_x))
    vy = min(prm[P_VY_HI], max(prm[P_VY_LO], 0.0))
    wz = min(prm[P_WZ_HI], max(prm[P_WZ_LO], yaw_rate))
    if bf[B_HAS] == 0.0:
        bf[B_X], bf[B_Y], bf[B_YAW] = mx, my, yaw
        bf[B_VX] = bf[B_VY] = bf[B_WZ] = 0.0
        bf[B_HAS] = 1.0
    dx, dy = integrate_twist_xy(bf[B_YAW], vx, vy, wz, dt)
    x, y = bf[B_X] + dx, bf[B_Y] + dy
    ryaw = bf[B_YAW] + wz * dt
    ex, ey = x - mx, y - my
    distance = math.hypot(ex, ey)
    if distance > prm[P_MAX_POS]:
        k = prm[P_MAX_POS] / distance
        x, y = mx + ex * k, my + ey * k
    if not math.isnan(prm[P_MAX_YAW]):
        yaw_error = (ryaw - yaw + math.pi) % (2.0 * math.pi) - math.pi
        if abs(yaw_error) > prm[P_MAX_YAW]:
            ryaw -= yaw_error - math.copysign(prm[P_MAX_YAW], yaw_error)
    c, sn = math.cos(ryaw), math.sin(ryaw)
    ref_vx, ref_vy, ref_wz = c * vx - sn * vy, sn * vx + c * vy, wz
    bf[B_X], bf[B_Y], bf[B_YAW] = x, y, ryaw
    bf[B_VX], bf[B_VY], bf[B_WZ] = ref_vx, ref_vy, ref_wz
    # command frame (CommandFrame.integrate)
    fyaw = bf[F_YAW]
    if abs(yaw_rate) > 1e-9:
        fdx = v_x / yaw_rate * (math.sin(fyaw + yaw_rate * dt) - math.sin(fyaw))
        fdy = -v_x / yaw_rate * (math.cos(fyaw + yaw_rate * dt) - math.cos(fyaw))
    else:
        fdx, fdy = v_x * dt * math.cos(fyaw), v_x * dt * math.sin(fyaw)
    bf[F_X], bf[F_Y] = bf[F_X] + fdx, bf[F_Y] + fdy
    bf[F_YAW] = fyaw + yaw_rate * dt
    standing = s[gc.GAIT] == sw[gc.STAND] and s[gc.PENDING] < 0
    n = leg.shape[0]
    if standing:
        # BaseReference.anchor over the feet
        sx = sy = 0.0
        for i in range(n):
            sx += poses[foot_fids[i], 9]
            sy += poses[foot_fids[i], 10]
        cx_, cy_ = sx / n, sy / n
        o0, o1 = bf[B_OX], bf[B_OY]
        bf[B_X], bf[B_Y] = cx_ + (c * o0 - sn * o1), cy_ + (sn * o0 + c * o1)
        bf[B_VX] = bf[B_VY] = bf[B_WZ] = 0.0
        if bf[WALKING] != 0.0:  # just stopped: CommandFrame.move_to
            bf[F_X], bf[F_Y], bf[F_YAW] = bf[B_X], bf[B_Y], ryaw
        bf[WALKING] = 0.0
    else:
        # CommandFrame.hold_near
        ddx, ddy = bf[F_X] - bf[B_X], bf[F_Y] - bf[B_Y]
        nd = math.hypot(ddx, ddy)
        if nd > prm[P_FRAME_DIST]:
            bf[F_X] = bf[B_X] + ddx * (prm[P_FRAME_DIST] / nd)
            bf[F_Y] = bf[B_Y] + ddy * (prm[P_FRAME_DIST] / nd)
        dyaw = bf[F_YAW] - ryaw
        if abs(dyaw) > prm[P_FRAME_YAW]:
            bf[F_YAW] = ryaw + math.copysign(prm[P_FRAME_YAW], dyaw)
        bf[WALKING] = 1.0
    # the base task's target
    base_R[0, 0], base_R[0, 1], base_R[1, 0], base_R[1, 1] = c, -sn, sn, c
    base_p[0], base_p[1], base_p[2] = bf[B_X], bf[B_Y], prm[P_BASE_Z]
    base_v[0], base_v[1], base_v[5] = ref_vx, ref_vy, ref_wz
    # feet
    g = int(s[gc.GAIT])
    duty, period = par[g, 0], par[g, 1]
    swing_T = (1.0 - duty) * period
    time = s[gc.TIME]
    replan = (
        v_x != bf[PLAN_VX] or yaw_rate != bf[PLAN_WZ] or time - bf[PLAN_AT] >= prm[P_REPLAN] - 1e-9
    )
    if replan:
        bf[PLAN_VX], bf[PLAN_WZ], bf[PLAN_AT] = v_x, yaw_rate, time
    freeze = prm[P_FREEZE]
    state = np.empty((3, 3))
    target = np.empty(3)
    bvx = bvy = 0.0
    have_v = False
    for i in range(n):
        if leg[i, gc.CONTACT] != 0.0:
            swm[i, S_ACTIVE] = 0.0
            continue
        phase = min(1.0, max(0.0, (leg[i, gc.PHASE] - duty) / (1 - duty)))
        active = swm[i, S_ACTIVE] != 0.0
        if not active or replan:
            if not have_v:  # the base frame's linear velocity, world axes
                for j in range(v.shape[0]):
                    bvx += J_base[0, j] * v[j]
                    bvy += J_base[1, j] * v[j]
                have_v = True
            t_td = (1.0 - leg[i, gc.PHASE]) * period
            t_st = duty * period
            if not active:
                for j in range(n):  # FootholdPlanner.reset
                    swm[j, S_FROZEN] = 0.0
                _foothold(prm, hips, i, mx, my, yaw, bvx, bvy, v_x, yaw_rate, t_td, t_st, target)
                fid = foot_fids[i]
                for a in range(3):
                    swm[i, S_START + a] = poses[fid, 9 + a]
                    swm[i, S_TARGET + a] = target[a]
                    state[0, a] = poses[fid, 9 + a]
                    state[1, a] = state[2, a] = 0.0
                swm[i, S_DURATION] = swing_T
                swm[i, S_APEX] = prm[P_SWING_H]
                swm[i, S_ACTIVE] = 1.0
                _swing_plan(swm, swh, swv, i, 0.0, state, True)
            else:
                # FootholdPlanner.target: held for the last freeze fraction of the swing
                late = freeze > 0.0 and phase >= 1.0 - freeze
                if late and swm[i, S_FROZEN] != 0.0:
                    for a in range(3):
                        target[a] = swm[i, S_FROZEN_P + a]
                else:
                    _foothold(
                        prm, hips, i, mx, my, yaw, bvx, bvy, v_x, yaw_rate, t_td, t_st, target
                    )
                    if late:
                        swm[i, S_FROZEN] = 1.0
                        for a in range(3):
                            swm[i, S_FROZEN_P + a] = target[a]
                    else:
                        swm[i, S_FROZEN] = 0.0
                # SwingTrajectory.retarget (an unchanged target changes nothing)
                if (
                    target[0] != swm[i, S_TARGET]
                    or target[1] != swm[i, S_TARGET + 1]
                    or target[2] != swm[i, S_TARGET + 2]
                ):
                    t = phase * swm[i, S_DURATION]
                    _swing_eval(swm, swh, swv, i, t, state)
                    same_height = target[2] == swm[i, S_TARGET + 2]
                    for a in range(3):
                        swm[i, S_TARGET + a] = target[a]
                    _swing_plan(swm, swh, swv, i, t, state, not same_height)
        _swing_eval(swm, swh, swv, i, phase * swm[i, S_DURATION], state)
        for a in range(3):
            foot_p[i, a] = state[0, a]
            foot_v[i, a] = state[1, a]
            foot_a[i, a] = state[2, a]
    projected = ee_step(
        rel_p,
        rel_R,
        reach,
        ref_p,
        ref_R,
        bf[F_X : F_GROUND + 1],
        dt,
        prm[P_EE_MAX_P],
        prm[P_EE_MAX_R],
        v_x,
        yaw_rate,
        poses,
        ee_fid,
        prm[P_KI],
        prm[P_KI_LIMIT],
        integral,
        target_p,
        target_R,
        target_v,
        target_a,
        goal,
    )
    for a in range(3):  # the world goal: position, rotation (given row by row)
        goal_p[a] = goal[a]
        for b in range(3):
            goal_R[a, b] = goal[3 + 3 * a + b]
    return int(bf[WALKING]) | (2 if projected else 0) | (int(s[gc.MASK]) << 2)


#: the kinds of :func:`walk_tick`'s arguments up to ``ee_fid`` (``_kernels.pack``'s codes)
WALK_TICK_SPEC = (
    "d1 d1 dC dC dC dC d1 d1 dC i1 dC dC d3 dC dC dC dF d1 d1 d1 d1 dC d1 d1 dF d1 d1 d1 d1 dF n n"
)

if _kernels._PACKABLE:
    from wbc_qp._kernels import _d1, _d3, _dC, _dF, _i1

    @njit
    def walk_tick_packed(t: np.ndarray, *per_tick) -> int:
        """:func:`walk_tick` with its arguments up to ``ee_fid`` in the table ``t``.

        ``t``: ``_kernels.pack`` of them with :data:`WALK_TICK_SPEC`; ``per_tick``: the
        arguments from ``poses`` on. The same numbers, one argument instead of thirty.
        """
        return walk_tick(
            _d1(t, 0),
            _d1(t, 1),
            _dC(t, 2),
            _dC(t, 3),
            _dC(t, 4),
            _dC(t, 5),
            _d1(t, 6),
            _d1(t, 7),
            _dC(t, 8),
            _i1(t, 9),
            _dC(t, 10),
            _dC(t, 11),
            _d3(t, 12),
            _dC(t, 13),
            _dC(t, 14),
            _dC(t, 15),
            _dF(t, 16),
            _d1(t, 17),
            _d1(t, 18),
            _d1(t, 19),
            _d1(t, 20),
            _dC(t, 21),
            _d1(t, 22),
            _d1(t, 23),
            _dF(t, 24),
            _d1(t, 25),
            _d1(t, 26),
            _d1(t, 27),
            _d1(t, 28),
            _dF(t, 29),
            t[4 * 30],
            t[4 * 31],
            *per_tick,
        )

    #: the kinds of :func:`walk_legged_tick`'s hand-off table: the scheduler's leg array
    #: (force scale in column ``FORCE``), the lane's contact parameters (force scale in
    #: column 3), the swing targets ``foot_p``, the per-leg row in the contact parameters
    #: (-1: a swing leg; -2: a stance leg whose contact the lane does not have), then one
    #: target translation (3,) per leg (a swing foot task's, written in place)
    HAND_SPEC = "dC dC dC i1"

    @njit
    def walk_legged_tick(
        t_fb, wt, poses, J_base, v, rel_p, rel_R, v_x, yaw_rate, hand, mask0, walking0,
        lt, lmask, q, post_q, tau_max, reg, force_w, force_share, bb_lo, bb_hi, bb_h,
        sp_fids, sp_pts, sp_margin, sp_h, jl_on, horizon, jl_dt, big, x, tau,
    ):  # fmt: skip
        """Run a walking tick whose stance did not change as one call: ``(flags, violation)``.

        The robot update's deferred frame batches (``t_fb``: their packed table; empty:
        already run), :func:`walk_tick_packed`, then, when the stance mask is still
        ``mask0`` and the walking flag ``walking0``, the hand-off the controller's Python
        otherwise does between the two kernels (each stance leg's force scale into the
        lane's contact parameters, each swing foot's target into its task's translation;
        ``hand``: :data:`HAND_SPEC`), then ``_kernels.legged_tick`` (from ``lt`` on: its
        arguments). The same kernels on the same arrays in the same order: the same
        numbers. ``violation`` is -2 when the stance or the walking flag changed (only
        the batches and the locomotion tick ran), else ``legged_tick``'s answer.
        """
        if t_fb.shape[0]:
            _kernels.frame_batches_packed(t_fb, v)
        flags = walk_tick_packed(wt, poses, J_base, v, rel_p, rel_R, v_x, yaw_rate)
        if (flags >> 2) != mask0 or (flags & 1) != walking0:
            return flags, -2.0
        leg, cpar, foot_p, rows = _dC(hand, 0), _dC(hand, 1), _dC(hand, 2), _i1(hand, 3)
        for i in range(rows.shape[0]):
            r = rows[i]
            if r >= 0:
                cpar[r, 3] = leg[i, gc.FORCE]
            elif r == -1:
                p = _d1(hand, 4 + i)
                p[0], p[1], p[2] = foot_p[i, 0], foot_p[i, 1], foot_p[i, 2]
        viol = _kernels.legged_tick(
            lt, lmask, v, q, post_q, tau_max, reg, force_w, force_share, bb_lo, bb_hi, bb_h,
            sp_fids, sp_pts, sp_margin, sp_h, jl_on, horizon, jl_dt, big, x, tau,
        )  # fmt: skip
        return flags, viol
