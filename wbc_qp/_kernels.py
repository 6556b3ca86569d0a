"""numba kernels of the hot path (see :mod:`wbc_qp._compiled` for the switch).

Each kernel does in one call what the reference path does in several numpy operations;
the reference code stays next to each call site and the tests compare the two. Kernels
write into the caller's buffers and allocate nothing per call (a few scalars aside).
Conventions: Jacobians are 6 x nv, LOCAL_WORLD_ALIGNED (linear rows first); rotation
vectors are ``log3`` of a rotation matrix, as Pinocchio's.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from wbc_qp._compiled import njit

_PI = math.pi


@njit
def log3(R: np.ndarray, out: np.ndarray, o: int) -> None:
    """Write the rotation vector of ``R`` (3 x 3) into ``out[o:o + 3]`` (Pinocchio's log3)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = 0.5 * (tr - 1.0)
    wx = 0.5 * (R[2, 1] - R[1, 2])
    wy = 0.5 * (R[0, 2] - R[2, 0])
    wz = 0.5 * (R[1, 0] - R[0, 1])
    if c >= 1.0:
        out[o], out[o + 1], out[o + 2] = wx, wy, wz
        return
    if c <= -1.0:
        c = -1.0
    theta = math.acos(c)
    if theta < 1e-4:  # sin(t) / t ~ 1 - t^2 / 6
        k = 1.0 + theta * theta / 6.0
        out[o], out[o + 1], out[o + 2] = k * wx, k * wy, k * wz
        return
    if theta < _PI - 1e-3:
        k = theta / math.sin(theta)
        out[o], out[o + 1], out[o + 2] = k * wx, k * wy, k * wz
        return
    # near pi: the axis from the diagonal (R = c I + (1 - c) a a^T + s [a]x), signs from
    # the skew part, the largest component first
    inv = 1.0 / (1.0 - c)
    ax = math.sqrt(max(0.0, (R[0, 0] - c) * inv))
    ay = math.sqrt(max(0.0, (R[1, 1] - c) * inv))
    az = math.sqrt(max(0.0, (R[2, 2] - c) * inv))
    if ax >= ay and ax >= az:
        if wx < 0.0:
            ax = -ax
        ay = math.copysign(ay, (R[0, 1] + R[1, 0]) * ax)
        az = math.copysign(az, (R[0, 2] + R[2, 0]) * ax)
    elif ay >= az:
        if wy < 0.0:
            ay = -ay
        ax = math.copysign(ax, (R[0, 1] + R[1, 0]) * ay)
        az = math.copysign(az, (R[1, 2] + R[2, 1]) * ay)
    else:
        if wz < 0.0:
            az = -az
        ax = math.copysign(ax, (R[0, 2] + R[2, 0]) * az)
        ay = math.copysign(ay, (R[1, 2] + R[2, 1]) * az)
    n = math.sqrt(ax * ax + ay * ay + az * az)
    k = theta / n
    out[o], out[o + 1], out[o + 2] = k * ax, k * ay, k * az


@njit
def exp3(w: np.ndarray, out: np.ndarray) -> None:
    """Write the rotation matrix ``exp([w]x)`` into ``out`` (3 x 3) (Rodrigues)."""
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    t = math.sqrt(t2)
    if t < 1e-4:
        a = 1.0 - t2 / 6.0
        b = 0.5 - t2 / 24.0
    else:
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    x, y, z = w[0], w[1], w[2]
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[2, 2] = 1.0 - b * (x * x + y * y)
    out[0, 1] = -a * z + b * x * y
    out[1, 0] = a * z + b * x * y
    out[0, 2] = a * y + b * x * z
    out[2, 0] = -a * y + b * x * z
    out[1, 2] = -a * x + b * y * z
    out[2, 1] = a * x + b * y * z


@njit
def pose_error(
    p_t: np.ndarray, R_t: np.ndarray, p: np.ndarray, R: np.ndarray, e: np.ndarray
) -> None:
    """Write ``[p_t - p, log3(R_t R^T)]`` into ``e`` (6,)."""
    M = np.empty((3, 3))
    for i in range(3):
        e[i] = p_t[i] - p[i]
        for j in range(3):
            M[i, j] = R_t[i, 0] * R[j, 0] + R_t[i, 1] * R[j, 1] + R_t[i, 2] * R[j, 2]
    log3(M, e, 3)


@njit
def pose_integral(
    p_t: np.ndarray,
    R_t: np.ndarray,
    poses: np.ndarray,
    fid: int,
    dt: float,
    limit: float,
    ki: float,
    ff: np.ndarray,
    integral: np.ndarray,
    acc: np.ndarray,
) -> None:
    """Integrate frame ``fid``'s pose error; write ``ff + ki * integral`` into ``acc``.

    The error is :func:`pose_error`'s ``[p_t - p, log3(R_t R^T)]`` against the frame's
    row of ``poses`` (``RobotModel.frame_poses``; ``R_t`` column-major (9,), as
    there); ``integral`` (6,) becomes ``clip(integral + e dt, -limit, limit)`` in place.
    """
    p, R, e = np.empty(3), np.empty((3, 3)), np.empty(6)
    pose_of(poses, fid, p, R)
    pose_error(p_t, R_t.reshape((3, 3)).T, p, R, e)
    for i in range(6):
        x = min(max(integral[i] + e[i] * dt, -limit), limit)
        integral[i] = x
        acc[i] = ff[i] + ki * x


@njit
def frame_reference(
    Jf: np.ndarray,
    drift: np.ndarray,
    v: np.ndarray,
    p_t: np.ndarray,
    R_t: np.ndarray,
    poses: np.ndarray,
    fid: int,
    kp: np.ndarray,
    kd: np.ndarray,
    vt: np.ndarray,
    aff: np.ndarray,
    r0: int,
    J: np.ndarray,
    ref: np.ndarray,
    m: int,
) -> None:
    """Write a frame task's rows ``r0 .. r0 + dim`` (dim = len(kp)) into ``J``, ``ref``.

    ``ref = a_ff + kp e + kd (v* - J v) - drift`` with the pose error ``e`` in world axes;
    the frame's placement is row ``fid`` of the (nframes, 12) ``poses``.
    """
    p = np.empty(3)
    R = np.empty((3, 3))
    pose_of(poses, fid, p, R)
    e = np.empty(6)
    pose_error(p_t, R_t, p, R, e)
    nv = v.shape[0]
    for i in range(kp.shape[0]):
        r = r0 + i
        jv = 0.0
        for j in range(nv):
            x = Jf[r, j]
            J[m + i, j] = x
            jv += x * v[j]
        ref[m + i] = aff[i] + kp[i] * e[r] + kd[i] * (vt[i] - jv) - drift[r]


@njit
def base_reference(
    Jf: np.ndarray,
    drift: np.ndarray,
    v: np.ndarray,
    p_t: np.ndarray,
    R_t: np.ndarray,
    poses: np.ndarray,
    fid: int,
    kp: np.ndarray,
    kd: np.ndarray,
    vt_world: np.ndarray,
    aff: np.ndarray,
    J: np.ndarray,
    ref: np.ndarray,
    m: int,
    vt_out: np.ndarray,
) -> None:
    """Write the base task's 6 rows in the heading frame (world turned by the yaw).

    Writes ``J`` and ``ref`` rows ``m .. m + 6`` and the heading-frame target velocity
    into ``vt_out``.
    """
    p = np.empty(3)
    R = np.empty((3, 3))
    pose_of(poses, fid, p, R)
    e = np.empty(6)
    pose_error(p_t, R_t, p, R, e)
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    nv = v.shape[0]
    for half in range(2):
        o = 3 * half
        # world -> heading: x' = c x + s y, y' = -s x + c y, z' = z
        ex, ey = e[o], e[o + 1]
        e[o], e[o + 1] = c * ex + s * ey, -s * ex + c * ey
        tx, ty = vt_world[o], vt_world[o + 1]
        vt_out[o], vt_out[o + 1], vt_out[o + 2] = c * tx + s * ty, -s * tx + c * ty, vt_world[o + 2]
        for k in range(3):
            r = o + k
            jv = 0.0
            for j in range(nv):
                if k == 0:
                    x = c * Jf[o, j] + s * Jf[o + 1, j]
                elif k == 1:
                    x = -s * Jf[o, j] + c * Jf[o + 1, j]
                else:
                    x = Jf[o + 2, j]
                J[m + r, j] = x
                jv += x * v[j]
            if k == 0:
                d = c * drift[o] + s * drift[o + 1]
            elif k == 1:
                d = -s * drift[o] + c * drift[o + 1]
            else:
                d = drift[o + 2]
            ref[m + r] = aff[r] + kp[r] * e[r] + kd[r] * (vt_out[r] - jv) - d


@njit
def posture_reference(
    e: np.ndarray,
    v: np.ndarray,
    nb: int,
    kp: np.ndarray,
    kd: np.ndarray,
    vt: np.ndarray,
    aff: np.ndarray,
    J: np.ndarray,
    ref: np.ndarray,
    m: int,
) -> None:
    """Write the posture task's rows (the joint dofs' selection) into ``J``, ``ref``."""
    n = e.shape[0]
    for i in range(n):
        row = J[m + i]
        row[:] = 0.0
        row[nb + i] = 1.0
        ref[m + i] = aff[i] + kp[i] * e[i] + kd[i] * (vt[i] - v[nb + i])


@njit
def generic_reference(
    Jt: np.ndarray,
    e: np.ndarray,
    drift: np.ndarray,
    v: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    vt: np.ndarray,
    aff: np.ndarray,
    J: np.ndarray,
    ref: np.ndarray,
    m: int,
) -> None:
    """Any task's ``(J, ref)`` from its Jacobian, error and drift into ``J[m:]``, ``ref[m:]``."""
    nv = v.shape[0]
    for i in range(Jt.shape[0]):
        jv = 0.0
        for j in range(nv):
            x = Jt[i, j]
            J[m + i, j] = x
            jv += x * v[j]
        ref[m + i] = aff[i] + kp[i] * e[i] + kd[i] * (vt[i] - jv) - drift[i]


@njit
def objective(
    J: np.ndarray, ref: np.ndarray, w: np.ndarray, reg: float, H: np.ndarray, g: np.ndarray
) -> None:
    """``H[:nv, :nv] = J^T W J + reg I`` and ``g[:nv] = -J^T W ref``, skipping zeros.

    Task rows are sparse (a frame row touches the base and one chain, a posture row one
    dof), so each row adds the outer product of its non-zero entries only.
    """
    m, nv = J.shape
    for i in range(nv):
        g[i] = 0.0
        for j in range(nv):
            H[i, j] = 0.0
    idx = np.empty(nv, dtype=np.int64)
    for r in range(m):
        wr = w[r]
        if wr == 0.0:
            continue
        k = 0
        for j in range(nv):
            if J[r, j] != 0.0:
                idx[k] = j
                k += 1
        wref = wr * ref[r]
        for a in range(k):
            ia = idx[a]
            wa = wr * J[r, ia]
            g[ia] -= J[r, ia] * wref
            for b in range(a, k):
                H[ia, idx[b]] += wa * J[r, idx[b]]
    for i in range(nv):
        H[i, i] += reg
        for j in range(i + 1, nv):
            H[j, i] = H[i, j]


@njit
def contact_rows(
    Jf: np.ndarray,
    drift: np.ndarray,
    v: np.ndarray,
    kd: float,
    A: np.ndarray,
    b: np.ndarray,
    r: int,
) -> None:
    """Write a point contact's ``J_c a = -drift - kd J_c v`` into ``A``, ``b`` rows ``r..``."""
    nv = v.shape[0]
    for i in range(3):
        jv = 0.0
        for j in range(nv):
            x = Jf[i, j]
            A[r + i, j] = x
            jv += x * v[j]
        b[r + i] = -drift[i] - kd * jv


@njit
def dynamics_rows(
    M: np.ndarray,
    nle: np.ndarray,
    nb: int,
    nc3: int,
    act: np.ndarray,
    tau_max: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    r_tau: int,
    n_tau: int,
) -> None:
    """Floating-base rows and torque-limit rows from ``M``, ``nle`` and ``J_c``.

    ``J_c`` is read from ``A[nb:nb + nc3, :nv]`` (the contact rows); the base rows are
    ``[M_b, -J_cb^T] x = -h_b`` and the torque rows ``-tau_max <= [M_a, -J_ca^T] x + h_a
    <= tau_max`` (``C[r_tau:r_tau + n_tau]``, none when ``n_tau`` is 0).
    """
    nv = M.shape[0]
    for i in range(nb):
        for j in range(nv):
            A[i, j] = M[i, j]
        for k in range(nc3):
            A[i, nv + k] = -A[nb + k, i]
        b[i] = -nle[i]
    for t in range(n_tau):
        a = act[t]
        row = r_tau + t
        for j in range(nv):
            C[row, j] = M[a, j]
        for k in range(nc3):
            C[row, nv + k] = -A[nb + k, a]
        lo[row] = -tau_max[a] - nle[a]
        hi[row] = tau_max[a] - nle[a]


@njit
def joint_limit_bounds(
    v: np.ndarray,
    q: np.ndarray,
    vmax: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    iv: np.ndarray,
    iq: np.ndarray,
    h: float,
    dt: float,
    lb: np.ndarray,
    ub: np.ndarray,
) -> None:
    """Acceleration bounds from velocity and position limits into ``lb``/``ub`` (nv,)."""
    nv = v.shape[0]
    for j in range(nv):
        lb[j] = (-vmax[j] - v[j]) / dt
        ub[j] = (vmax[j] - v[j]) / dt
    h2 = h * h
    for k in range(iv.shape[0]):
        j = iv[k]
        qj, vj = q[iq[k]], v[j]
        lb[j] = max(2.0 * (q_lo[j] - qj - vj * h) / h2, lb[j])
        ub[j] = min(2.0 * (q_hi[j] - qj - vj * h) / h2, ub[j])
    for j in range(nv):
        if lb[j] > ub[j]:
            mid = 0.5 * (lb[j] + ub[j])
            lb[j] = mid
            ub[j] = mid


@njit
def base_bound_rows(
    R: np.ndarray,
    z: float,
    Jf: np.ndarray,
    drift: np.ndarray,
    P: np.ndarray,
    Jw: np.ndarray,
    masks: np.ndarray,
    dz: np.ndarray,
    v: np.ndarray,
    h: float,
    lo_b: np.ndarray,
    hi_b: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    r0: int,
) -> None:
    """:class:`BaseBounds`' rows (height, pitch, height frames) into ``C[r0:, :nv]``.

    ``P`` (k x 3) are the height frames' positions, ``dz`` their z drifts, ``Jw`` the
    joint Jacobians (6 x nv) and ``masks`` (k x nv) their supports.
    """
    nv = v.shape[0]
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    k = 2 + P.shape[0]
    h2 = h * h
    for i in range(k):
        row = r0 + i
        if i == 0:
            for j in range(nv):
                C[row, j] = Jf[2, j]
            d = drift[2]
            value = z
        elif i == 1:
            for j in range(nv):
                C[row, j] = -s * Jf[3, j] + c * Jf[4, j]
            d = -s * drift[3] + c * drift[4]
            h0 = c * R[0, 0] + s * R[1, 0]
            h1 = -s * R[0, 0] + c * R[1, 0]
            value = math.atan2(-R[2, 0], math.sqrt(h0 * h0 + h1 * h1))
        else:
            f = i - 2
            px, py = P[f, 0], P[f, 1]
            for j in range(nv):
                C[row, j] = masks[f, j] * (Jw[2, j] + py * Jw[3, j] - px * Jw[4, j])
            d = dz[f]
            value = P[f, 2]
        vel = 0.0
        for j in range(nv):
            vel += C[row, j] * v[j]
        a = 2.0 * (lo_b[i] - value - vel * h) / h2 - d
        bb = 2.0 * (hi_b[i] - value - vel * h) / h2 - d
        if a > bb:  # bounds set crossed: keep the row feasible
            a, bb = bb, a
        lo[row] = a
        hi[row] = bb


@njit
def support_rows(
    pts: np.ndarray,
    com: np.ndarray,
    com_v: np.ndarray,
    drift: np.ndarray,
    Jcom: np.ndarray,
    margin: float,
    h: float,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    r0: int,
) -> None:
    """:class:`SupportPolygon`'s rows (one per foot, unused rows free) into ``C[r0:]``.

    The convex hull of the (k, 2) foot points by the monotone chain (counter-clockwise),
    then per edge ``n . (c + c_dot h + c_ddot h^2 / 2) <= b - margin`` with the
    move-back floor of a state already outside.
    """
    k = pts.shape[0]
    nv = Jcom.shape[1]
    # lexicographic sort (x, then y) by insertion on the few points
    srt = np.empty((k, 2))
    for i in range(k):
        srt[i, 0], srt[i, 1] = pts[i, 0], pts[i, 1]
    for i in range(1, k):
        j = i
        while j > 0 and (
            srt[j - 1, 0] > srt[j, 0] or (srt[j - 1, 0] == srt[j, 0] and srt[j - 1, 1] > srt[j, 1])
        ):
            tx, ty = srt[j - 1, 0], srt[j - 1, 1]
            srt[j - 1, 0], srt[j - 1, 1] = srt[j, 0], srt[j, 1]
            srt[j, 0], srt[j, 1] = tx, ty
            j -= 1
    hull = np.empty((2 * k, 2))
    n_h = 0
    for i in range(k):  # lower chain
        while (
            n_h >= 2
            and (
                (hull[n_h - 1, 0] - hull[n_h - 2, 0]) * (srt[i, 1] - hull[n_h - 2, 1])
                - (hull[n_h - 1, 1] - hull[n_h - 2, 1]) * (srt[i, 0] - hull[n_h - 2, 0])
            )
            <= 0.0
        ):
            n_h -= 1
        hull[n_h, 0], hull[n_h, 1] = srt[i, 0], srt[i, 1]
        n_h += 1
    base = n_h
    for i in range(k - 2, -1, -1):  # upper chain
        while (
            n_h > base
            and (
                (hull[n_h - 1, 0] - hull[n_h - 2, 0]) * (srt[i, 1] - hull[n_h - 2, 1])
                - (hull[n_h - 1, 1] - hull[n_h - 2, 1]) * (srt[i, 0] - hull[n_h - 2, 0])
            )
            <= 0.0
        ):
            n_h -= 1
        hull[n_h, 0], hull[n_h, 1] = srt[i, 0], srt[i, 1]
        n_h += 1
    n_h -= 1  # the last point repeats the first
    h2 = h * h
    for e in range(k):
        row = r0 + e
        lo[row] = -np.inf
        if e >= n_h:
            for j in range(nv):
                C[row, j] = 0.0
            hi[row] = np.inf
            continue
        nxt = e + 1 if e + 1 < n_h else 0
        ex, ey = hull[nxt, 0] - hull[e, 0], hull[nxt, 1] - hull[e, 1]
        nn = math.sqrt(ex * ex + ey * ey)
        nx, ny = ey / nn, -ex / nn
        b = nx * hull[e, 0] + ny * hull[e, 1] - margin
        for j in range(nv):
            C[row, j] = nx * Jcom[0, j] + ny * Jcom[1, j]
        nd = nx * drift[0] + ny * drift[1]
        ncd = nx * com_v[0] + ny * com_v[1]
        val = 2.0 * (b - (nx * (com[0] + com_v[0] * h) + ny * (com[1] + com_v[1] * h))) / h2 - nd
        hi[row] = max(val, -nd - 2.0 * ncd / h)


@njit
def violation(
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    x: np.ndarray,
) -> float:
    """Return the largest constraint violation of ``x`` (inf if ``x`` is not finite)."""
    n = x.shape[0]
    for j in range(n):
        if not math.isfinite(x[j]):
            return math.inf
    worst = 0.0
    for i in range(A.shape[0]):
        r = -b[i]
        for j in range(n):
            r += A[i, j] * x[j]
        worst = max(worst, abs(r))
    for i in range(C.shape[0]):
        r = 0.0
        for j in range(n):
            r += C[i, j] * x[j]
        worst = max(worst, lo[i] - r, r - hi[i])
    for j in range(n):
        worst = max(worst, lb[j] - x[j], x[j] - ub[j])
    return worst


def eq_workspace_sizes(n: int, m: int, n_in: int) -> tuple[int, int]:
    """Sizes of :func:`eq_reduce`'s float64 and int32 workspaces (0, 0: nothing to reduce).

    For ``n`` variables, ``m`` equality and ``n_in`` inequality rows.
    """
    if m == 0 or m >= n:
        return 0, 0
    k, rows = n - m, m + n_in
    floats = m * (n + 1) + k * k + k + rows * k + 2 * (k + rows) + k + 2 * m * k + 2 * m
    return floats, EQ_SENSE * n + m + 1 + k + rows


#: where DAQP's ``sense`` of the reduced problem starts in :func:`eq_reduce`'s int32
#: workspace (after ``EQ_SENSE * n + m + 1`` entries)
EQ_SENSE = 4


@njit
def eq_views(n: int, m: int, n_in: int, E: np.ndarray) -> tuple:
    """Return the reduced problem's parts of :func:`eq_reduce`'s workspace.

    ``Hr, gr, Sr, up, lw, y``: objective, rows, upper and lower bounds (DAQP's stacked
    form), the answer.
    """
    k, rows = n - m, m + n_in
    o = m * (n + 1)
    Hr = E[o : o + k * k].reshape((k, k))
    o += k * k
    gr = E[o : o + k]
    o += k
    Sr = E[o : o + rows * k].reshape((rows, k))
    o += rows * k
    up = E[o : o + k + rows]
    o += k + rows
    lw = E[o : o + k + rows]
    o += k + rows
    y = E[o : o + k]
    return Hr, gr, Sr, up, lw, y


@njit
def _eq_parts(n: int, m: int, n_in: int, E: np.ndarray) -> tuple:
    """Return the elimination's own parts of the workspace: ``W, D, d, W1, tB``."""
    k, rows = n - m, m + n_in
    W = E[: m * (n + 1)].reshape((m, n + 1))
    o = m * (n + 1) + k * k + k + rows * k + 2 * (k + rows) + k
    D = E[o : o + m * k].reshape((m, k))
    o += m * k
    W1 = E[o : o + m * k].reshape((m, k))
    o += m * k
    d = E[o : o + m]
    tB = E[o + m : o + 2 * m]
    return W, D, d, W1, tB


@njit
def eq_reduce(
    H: np.ndarray,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    big: float,
    E: np.ndarray,
    Ei: np.ndarray,
) -> int:
    """Eliminate ``A x = b`` from the QP; the rest is an inequality-only QP in ``n - m`` unknowns.

    Gauss-Jordan elimination of ``[A | b]``, the sparsest rows first, each row's pivot
    among its entries within 10x of its largest in the columns not yet taken (threshold
    pivoting; of those the column with the fewest entries, to keep the fill-in low),
    picks ``m`` basic variables ``x_B`` (``Ei[:m]``, the others ``x_N`` after them):
    ``x_B = d + D x_N``. With ``x_N = y`` the objective becomes ``1/2 y^T Hr y + gr^T y``
    (``Hr = H_NN + H_NB D + D^T (H_BB D + H_BN)``), the bounds of ``x_N`` stay ``y``'s
    bounds, and the rows of the reduced problem (``Sr``, bounds ``lw``/``up`` after ``y``'s
    own, DAQP's stacked form) are the basic variables' finite bounds, then ``C``'s rows
    (``C_N + C_B D``, offsets ``C_B d``). Returns the number of rows, or -1 when a pivot is
    below ``1e-10`` of ``A``'s largest entry (rank-deficient ``A``: nothing reduced).
    """
    n, m, n_in = H.shape[0], A.shape[0], C.shape[0]
    k = n - m
    W, D, d, W1, tB = _eq_parts(n, m, n_in, E)
    Hr, gr, Sr, up, lw, _ = eq_views(n, m, n_in, E)
    order, used = Ei[:n], Ei[n : 2 * n]
    rowseq, colcount, nz = Ei[2 * n : 2 * n + m], Ei[2 * n + m : 3 * n + m], Ei[3 * n + m :]
    amax = 0.0
    for j in range(n):
        colcount[j] = 0
    for i in range(m):
        cnt = 0
        for j in range(n):
            a = A[i, j]
            W[i, j] = a
            amax = max(amax, abs(a))
            if a != 0.0:
                cnt += 1
                colcount[j] += 1
        W[i, n] = b[i]
        # the rows by their number of entries, fewest first (fill-in kept low)
        t = i
        while t > 0 and nz[rowseq[t - 1]] > cnt:
            rowseq[t] = rowseq[t - 1]
            t -= 1
        rowseq[t] = i
        nz[i] = cnt
    for j in range(n):
        used[j] = 0
    tol = 1e-10 * amax
    for t in range(m):
        r = rowseq[t]
        rowmax = 0.0
        for j in range(n):
            if used[j] == 0:
                rowmax = max(rowmax, abs(W[r, j]))
        if not rowmax > tol:
            return -1
        # threshold pivoting: of the entries within 10x of the row's largest, the one in
        # the column with the fewest entries
        bj, few, big_a = -1, n + m + 1, 0.0
        for j in range(n):
            a = abs(W[r, j])
            if used[j] == 0 and a >= 0.1 * rowmax:
                if colcount[j] < few or (colcount[j] == few and a > big_a):
                    bj, few, big_a = j, colcount[j], a
        used[bj] = 1
        order[t] = bj
        inv = 1.0 / W[r, bj]
        cnt = 0
        for j in range(n + 1):
            if W[r, j] != 0.0:
                W[r, j] *= inv
                nz[cnt] = j
                cnt += 1
        W[r, bj] = 1.0
        for i in range(m):
            f = W[i, bj]
            if i != r and f != 0.0:
                for q in range(cnt):
                    j = nz[q]
                    W[i, j] -= f * W[r, j]
                W[i, bj] = 0.0
    c = m
    for j in range(n):
        if used[j] == 0:
            order[c] = j
            c += 1
    for t in range(m):
        r = rowseq[t]
        for c in range(k):
            D[t, c] = -W[r, order[m + c]]
        d[t] = W[r, n]
    # W1 = H_BB D + H_BN, tB = H_BB d + g_B (inner loops along rows of D: contiguous; H
    # is sparse, a task touching the base and one chain: its zeros skipped, adding only
    # signed zeros' difference)
    for r in range(m):
        br = order[r]
        s = g[br]
        for c in range(k):
            W1[r, c] = H[br, order[m + c]]
        for q in range(m):
            h = H[br, order[q]]
            if h != 0.0:
                s += h * d[q]
                for c in range(k):
                    W1[r, c] += h * D[q, c]
        tB[r] = s
    # Hr = H_NN + H_NB D + D^T W1, gr = H_NB d + g_N + D^T tB
    for a in range(k):
        na = order[m + a]
        s = g[na]
        for c in range(k):
            Hr[a, c] = H[na, order[m + c]]
        for q in range(m):
            h, e = H[na, order[q]], D[q, a]
            s += h * d[q] + e * tB[q]
            # (whole rows: faster than the upper triangle alone)
            if h != 0.0:
                for c in range(k):
                    Hr[a, c] += h * D[q, c] + e * W1[q, c]
            else:
                for c in range(k):
                    Hr[a, c] += e * W1[q, c]
        gr[a] = s
        up[a] = min(ub[na], big)
        lw[a] = max(lb[na], -big)
    for a in range(k):  # the upper triangle mirrored: exactly symmetric
        for c in range(a + 1, k):
            Hr[c, a] = Hr[a, c]
    rows = 0
    for r in range(m):
        br = order[r]
        if lb[br] > -big or ub[br] < big:
            for c in range(k):
                Sr[rows, c] = D[r, c]
            up[k + rows] = min(ub[br] - d[r], big)
            lw[k + rows] = max(lb[br] - d[r], -big)
            rows += 1
    for i in range(n_in):
        off = 0.0
        for c in range(k):
            Sr[rows, c] = C[i, order[m + c]]
        for r in range(m):
            cb = C[i, order[r]]
            if cb != 0.0:
                off += cb * d[r]
                for c in range(k):
                    Sr[rows, c] += cb * D[r, c]
        up[k + rows] = min(hi[i] - off, big)
        lw[k + rows] = max(lo[i] - off, -big)
        rows += 1
    return rows


@njit
def eq_recover(
    E: np.ndarray, Ei: np.ndarray, n: int, m: int, n_in: int, y: np.ndarray, x: np.ndarray
) -> None:
    """Map the reduced problem's answer ``y`` back: ``x_N = y``, ``x_B = d + D y``."""
    k = n - m
    _, D, d, _, _ = _eq_parts(n, m, n_in, E)
    order = Ei[:n]
    for c in range(k):
        x[order[m + c]] = y[c]
    for r in range(m):
        s = d[r]
        for c in range(k):
            s += D[r, c] * y[c]
        x[order[r]] = s


@njit
def daqp_stack(
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    big: float,
    S: np.ndarray,
    upper: np.ndarray,
    lower: np.ndarray,
) -> None:
    """DAQP's stacked form ``lower <= [I; A; C] x <= upper`` (bounds clipped to ``big``)."""
    n = lb.shape[0]
    k = A.shape[0]
    for i in range(k):
        for j in range(n):
            S[i, j] = A[i, j]
        upper[n + i] = min(b[i], big)
        lower[n + i] = max(b[i], -big)
    for i in range(C.shape[0]):
        for j in range(n):
            S[k + i, j] = C[i, j]
        upper[n + k + i] = min(hi[i], big)
        lower[n + k + i] = max(lo[i], -big)
    for j in range(n):
        upper[j] = min(ub[j], big)
        lower[j] = max(lb[j], -big)


@njit
def id_torques(
    M: np.ndarray,
    nle: np.ndarray,
    Jc: np.ndarray,
    x: np.ndarray,
    act: np.ndarray,
    tau: np.ndarray,
) -> None:
    """``tau = M_a a + h_a - J_ca^T f`` (``x = [a, f]``, ``Jc`` the stacked contact rows)."""
    nv = M.shape[0]
    nf = Jc.shape[0]
    for t in range(act.shape[0]):
        i = act[t]
        s = nle[i]
        for j in range(nv):
            s += M[i, j] * x[j]
        for k in range(nf):
            s -= Jc[k, i] * x[nv + k]
        tau[t] = s


@njit
def arm_friction(
    Jf: np.ndarray,
    cols: np.ndarray,
    vt: np.ndarray,
    friction: np.ndarray,
    damping: float,
    out: np.ndarray,
    out_idx: np.ndarray,
    scale: float = 0.02,
) -> None:
    """``out[out_idx] = friction * tanh(v_ref / scale)``, ``v_ref = J^T (J J^T + d I)^-1 v*``.

    ``J`` = the columns ``cols`` of the 6-row Jacobian ``Jf``; the 6 x 6 system is solved
    by Cholesky (it is symmetric positive definite for ``d > 0``).
    """
    n = cols.shape[0]
    G = np.empty((6, 6))
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for k in range(n):
                s += Jf[i, cols[k]] * Jf[j, cols[k]]
            G[i, j] = s
            G[j, i] = s
        G[i, i] += damping
    L = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            s = G[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    y = np.empty(6)
    for i in range(6):
        s = vt[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(5, -1, -1):
        s = y[i]
        for k in range(i + 1, 6):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]
    for k in range(n):
        c = cols[k]
        s = 0.0
        for i in range(6):
            s += Jf[i, c] * y[i]
        out[out_idx[k]] = friction[k] * math.tanh(s / scale)


@njit
def ee_track(
    goal_p: np.ndarray,
    goal_R: np.ndarray,
    ref_p: np.ndarray,
    ref_R: np.ndarray,
    frame: np.ndarray,
    dt: float,
    max_p: float,
    max_r: float,
    v_x: float,
    wz: float,
    out: np.ndarray,
) -> None:
    """Step the EE reference toward the goal under rate limits, in the command frame.

    ``frame`` = (x, y, yaw, ground) is the command frame. ``out`` (42,) receives the new
    reference in the command frame (position 0:3, rotation 3:12 row-major), in the world
    (12:15, 15:24) and its world velocity (24:30: linear, angular), which adds the
    frame's commanded twist (forward ``v_x``, yaw rate ``wz``) to the reference's own;
    and the goal in the world (30:33, 33:42).
    """
    step_p = np.empty(3)
    dist2 = 0.0
    for i in range(3):
        step_p[i] = goal_p[i] - ref_p[i]
        dist2 += step_p[i] * step_p[i]
    dist = math.sqrt(dist2)
    if dist > max_p:
        for i in range(3):
            step_p[i] *= max_p / dist
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = (
                goal_R[i, 0] * ref_R[j, 0] + goal_R[i, 1] * ref_R[j, 1] + goal_R[i, 2] * ref_R[j, 2]
            )
    step_r = np.empty(3)
    log3(M, step_r, 0)
    ang = math.sqrt(step_r[0] ** 2 + step_r[1] ** 2 + step_r[2] ** 2)
    if ang > max_r:
        for i in range(3):
            step_r[i] *= max_r / ang
    E = np.empty((3, 3))
    exp3(step_r, E)
    c, s = math.cos(frame[2]), math.sin(frame[2])
    for i in range(3):
        out[i] = ref_p[i] + step_p[i]
        for j in range(3):
            out[3 + 3 * i + j] = (
                E[i, 0] * ref_R[0, j] + E[i, 1] * ref_R[1, j] + E[i, 2] * ref_R[2, j]
            )
    # world = Rz(yaw) * rel + (x, y, ground)
    px, py, pz = out[0], out[1], out[2]
    out[12] = c * px - s * py + frame[0]
    out[13] = s * px + c * py + frame[1]
    out[14] = pz + frame[3]
    for j in range(3):
        a, b = out[3 + j], out[6 + j]
        out[15 + j] = c * a - s * b
        out[18 + j] = s * a + c * b
        out[21 + j] = out[9 + j]
    lx, ly = out[12] - frame[0], out[13] - frame[1]
    sx, sy = step_p[0] / dt, step_p[1] / dt
    out[24] = c * sx - s * sy + c * v_x - wz * ly
    out[25] = s * sx + c * sy + s * v_x + wz * lx
    out[26] = step_p[2] / dt
    rx, ry = step_r[0] / dt, step_r[1] / dt
    out[27] = c * rx - s * ry
    out[28] = s * rx + c * ry
    out[29] = step_r[2] / dt + wz
    out[30] = c * goal_p[0] - s * goal_p[1] + frame[0]
    out[31] = s * goal_p[0] + c * goal_p[1] + frame[1]
    out[32] = goal_p[2] + frame[3]
    for j in range(3):
        a, b = goal_R[0, j], goal_R[1, j]
        out[33 + j] = c * a - s * b
        out[36 + j] = s * a + c * b
        out[39 + j] = goal_R[2, j]


@njit
def finish_torques(
    tau: np.ndarray,
    damping: np.ndarray,
    v: np.ndarray,
    act: np.ndarray,
    ff: np.ndarray,
    tau_max: np.ndarray,
) -> None:
    """``tau += damping v + ff`` on the actuated dofs, clipped to ``+-tau_max``, in place."""
    for t in range(act.shape[0]):
        i = act[t]
        x = tau[t] + damping[i] * v[i] + ff[t]
        tau[t] = min(max(x, -tau_max[i]), tau_max[i])


@njit
def legged_torques(
    M: np.ndarray,
    nle: np.ndarray,
    Jc: np.ndarray,
    x: np.ndarray,
    act: np.ndarray,
    Jf: np.ndarray,
    cols: np.ndarray,
    vt: np.ndarray,
    friction: np.ndarray,
    eps: float,
    ff: np.ndarray,
    ff_idx: np.ndarray,
    damping: np.ndarray,
    v: np.ndarray,
    tau_max: np.ndarray,
    tau: np.ndarray,
) -> None:
    """:func:`id_torques`, :func:`arm_friction` into ``ff`` and :func:`finish_torques`, one call.

    The walking controller's torques from the QP answer ``x``: inverse dynamics, the arm's
    friction feed-forward (``ff``'s entries off the arm stay as they are, zero), damping
    and the clip.
    """
    id_torques(M, nle, Jc, x, act, tau)
    arm_friction(Jf, cols, vt, friction, eps, ff, ff_idx)
    finish_torques(tau, damping, v, act, ff, tau_max)


@njit
def all_finite2(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every entry of the 1-D arrays ``a`` and ``b`` is finite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return False
    return True


@njit
def pose_check(p: np.ndarray, R: np.ndarray, tol: float) -> int:
    """0 if ``p`` (3,) and ``R`` (3, 3) are finite and ``R`` a proper rotation, else 1.

    A proper rotation: ``max |R^T R - I| <= tol`` and ``det R > 0``.
    """
    for i in range(3):
        if not math.isfinite(p[i]):
            return 1
        for j in range(3):
            if not math.isfinite(R[i, j]):
                return 1
    for i in range(3):
        for j in range(3):
            s = -1.0 if i == j else 0.0
            for k in range(3):
                s += R[k, i] * R[k, j]
            if abs(s) > tol:
                return 1
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return 0 if det > 0 else 1


@njit
def point_drift_z(
    dJ: np.ndarray, Jw: np.ndarray, masks: np.ndarray, P: np.ndarray, v: np.ndarray, out: np.ndarray
) -> None:
    """World z acceleration at zero joint acceleration of the points ``P`` (k x 3).

    Each point is fixed to a body that the velocity coordinates of its ``masks`` row
    (k x nv, 0/1) move; ``Jw`` and ``dJ`` are the joint Jacobians and their time
    derivative (6 x nv, world frame, at the origin). With the body's spatial velocity
    ``(v_o, w)`` and acceleration ``(a_o, al)`` at the origin, the point accelerates at
    ``a_o + al x p + w x (v_o + w x p)``.
    """
    nv = v.shape[0]
    for f in range(P.shape[0]):
        vo0 = vo1 = vo2 = w0 = w1 = w2 = ao2 = al0 = al1 = 0.0
        for j in range(nv):
            vj = masks[f, j] * v[j]
            vo0 += Jw[0, j] * vj
            vo1 += Jw[1, j] * vj
            vo2 += Jw[2, j] * vj
            w0 += Jw[3, j] * vj
            w1 += Jw[4, j] * vj
            w2 += Jw[5, j] * vj
            ao2 += dJ[2, j] * vj
            al0 += dJ[3, j] * vj
            al1 += dJ[4, j] * vj
        px, py, pz = P[f, 0], P[f, 1], P[f, 2]
        # p_dot = v_o + w x p
        pd0 = vo0 + w1 * pz - w2 * py
        pd1 = vo1 + w2 * px - w0 * pz
        out[f] = ao2 + (al0 * py - al1 * px) + (w0 * pd1 - w1 * pd0)


@njit
def ik_bounds(
    q: np.ndarray,
    vmax: np.ndarray,
    iv: np.ndarray,
    iq: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    gain: float,
    dt: float,
    lb: np.ndarray,
    ub: np.ndarray,
) -> None:
    """Differential-IK velocity box: ``+-vmax`` and the joint limits.

    The limited joints ``iv`` (positions ``q[iq]``) may cover ``gain`` of the distance
    to a limit in one step ``dt``, never less than zero (a joint past its limit stays).
    """
    for j in range(vmax.shape[0]):
        lb[j] = -vmax[j]
        ub[j] = vmax[j]
    for k in range(iv.shape[0]):
        j = iv[k]
        qj = q[iq[k]]
        low = min(gain * (q_lo[k] - qj) / dt, 0.0)
        high = max(gain * (q_hi[k] - qj) / dt, 0.0)
        lb[j] = max(low, -vmax[j])
        ub[j] = min(high, vmax[j])


@njit
def base_bounds_from_poses(
    poses: np.ndarray,
    fid: int,
    fids: np.ndarray,
    Jf: np.ndarray,
    drift: np.ndarray,
    Jw: np.ndarray,
    dJ: np.ndarray,
    masks: np.ndarray,
    v: np.ndarray,
    h: float,
    lo_b: np.ndarray,
    hi_b: np.ndarray,
    P: np.ndarray,
    dz: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    r0: int,
) -> None:
    """:func:`base_bound_rows` with the placements read from the (nframes, 12) ``poses``.

    ``fid`` is the base frame, ``fids`` the height frames (their positions go to ``P``,
    their z drifts, by :func:`point_drift_z` from ``dJ``, to ``dz``).
    """
    R = np.empty((3, 3))
    for c in range(3):
        for r in range(3):
            R[r, c] = poses[fid, 3 * c + r]
    for f in range(fids.shape[0]):
        for i in range(3):
            P[f, i] = poses[fids[f], 9 + i]
    if fids.shape[0]:
        point_drift_z(dJ, Jw, masks, P, v, dz)
    base_bound_rows(R, poses[fid, 11], Jf, drift, P, Jw, masks, dz, v, h, lo_b, hi_b, C, lo, hi, r0)


@njit
def gather_xy(poses: np.ndarray, fids: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = (x, y)`` of frame ``fids[i]``'s position, from the (nframes, 12) poses."""
    for i in range(fids.shape[0]):
        out[i, 0] = poses[fids[i], 9]
        out[i, 1] = poses[fids[i], 10]


@njit
def pose_of(poses: np.ndarray, fid: int, p: np.ndarray, R: np.ndarray) -> None:
    """Frame ``fid``'s position into ``p`` (3,) and rotation into ``R`` (3, 3)."""
    for c in range(3):
        p[c] = poses[fid, 9 + c]
        for r in range(3):
            R[r, c] = poses[fid, 3 * c + r]


@njit
def ee_step(
    rel_p: np.ndarray,
    rel_R: np.ndarray,
    reach: np.ndarray,
    ref_p: np.ndarray,
    ref_R: np.ndarray,
    frame: np.ndarray,
    dt: float,
    max_p: float,
    max_r: float,
    v_x: float,
    wz: float,
    poses: np.ndarray,
    fid: int,
    ki: float,
    integral_limit: float,
    integral: np.ndarray,
    target_p: np.ndarray,
    target_R: np.ndarray,
    target_v: np.ndarray,
    target_a: np.ndarray,
    goal: np.ndarray,
) -> bool:
    """One tick of the EE target: reach projection, rate limit, integral; True if projected.

    ``rel_p``, ``rel_R``: the commanded target in the command frame; ``reach`` = (shoulder
    x, y, z, r_lo, r_hi, z_lo, z_hi): the reach set it is projected onto (a point within
    1e-9 + 1e-5 |t| of the target counts as not moved); then :func:`ee_track` steps the
    rate-limited reference ``ref_p``, ``ref_R`` (in the frame, updated in place) and writes
    the world reference into ``target_p``, ``target_R``, its velocity into ``target_v``
    and the world goal into ``goal`` (12: position, rotation row-major). With ``ki`` > 0
    the integral (3,) of the world position error against frame ``fid``'s position in
    ``poses`` is kept within ``integral_limit`` near the target (0.08 m) and reset
    farther off, and ``target_a[:3] = ki * integral``.
    """
    s0, s1, s2 = reach[0], reach[1], reach[2]
    r_lo, r_hi, z_lo, z_hi = reach[3], reach[4], reach[5], reach[6]
    t0, t1, t2 = rel_p[0], rel_p[1], rel_p[2]
    p0, p1, p2 = t0, t1, min(max(t2, z_lo), z_hi)
    d0, d1, d2 = p0 - s0, p1 - s1, p2 - s2
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if dist > r_hi or dist < r_lo:
        k = min(max(dist, r_lo), r_hi) / max(dist, 1e-9)
        p0, p1, p2 = s0 + d0 * k, s1 + d1 * k, min(max(s2 + d2 * k, z_lo), z_hi)
    projected = (
        abs(p0 - t0) > 1e-9 + 1e-5 * abs(t0)
        or abs(p1 - t1) > 1e-9 + 1e-5 * abs(t1)
        or abs(p2 - t2) > 1e-9 + 1e-5 * abs(t2)
    )
    g = np.empty(3)
    if projected:
        g[0], g[1], g[2] = p0, p1, p2
    else:
        g[0], g[1], g[2] = t0, t1, t2
    out = np.empty(42)
    ee_track(g, rel_R, ref_p, ref_R, frame, dt, max_p, max_r, v_x, wz, out)
    for i in range(3):
        ref_p[i] = out[i]
        target_p[i] = out[12 + i]
        for j in range(3):
            ref_R[i, j] = out[3 + 3 * i + j]
            target_R[i, j] = out[15 + 3 * i + j]
    for i in range(6):
        target_v[i] = out[24 + i]
    for i in range(12):
        goal[i] = out[30 + i]
    if ki > 0:
        e0 = out[12] - poses[fid, 9]
        e1 = out[13] - poses[fid, 10]
        e2 = out[14] - poses[fid, 11]
        if e0 * e0 + e1 * e1 + e2 * e2 > 0.08**2:
            for i in range(3):
                integral[i] = 0.0
                target_a[i] = ki * 0.0
        else:
            e = (e0, e1, e2)
            for i in range(3):
                x = min(max(integral[i] + e[i] * dt, -integral_limit), integral_limit)
                integral[i] = x
                target_a[i] = ki * x
    return projected


@njit
def frame_jacobians(
    Jw: np.ndarray, poses: np.ndarray, fids: np.ndarray, masks: np.ndarray, out: np.ndarray
) -> None:
    """LOCAL_WORLD_ALIGNED Jacobians (k, 6, nv) of frames ``fids`` from the joint Jacobians.

    ``Jw`` (6 x nv) holds every joint's motion in the world frame at the origin; frame
    ``f`` at ``p`` moves with the columns of its support (``masks[f]``, 0/1) as
    ``(v_o + w x p, w)``.
    """
    nv = Jw.shape[1]
    for f in range(fids.shape[0]):
        px, py, pz = poses[fids[f], 9], poses[fids[f], 10], poses[fids[f], 11]
        for j in range(nv):
            if masks[f, j] == 0.0:
                for r in range(6):
                    out[f, r, j] = 0.0
                continue
            w0, w1, w2 = Jw[3, j], Jw[4, j], Jw[5, j]
            out[f, 0, j] = Jw[0, j] + (w1 * pz - w2 * py)
            out[f, 1, j] = Jw[1, j] + (w2 * px - w0 * pz)
            out[f, 2, j] = Jw[2, j] + (w0 * py - w1 * px)
            out[f, 3, j] = w0
            out[f, 4, j] = w1
            out[f, 5, j] = w2


@njit
def frame_batches(
    Jw: np.ndarray,
    dJ: np.ndarray,
    poses: np.ndarray,
    jac_fids: np.ndarray,
    jac_masks: np.ndarray,
    jac_out: np.ndarray,
    drift_fids: np.ndarray,
    drift_masks: np.ndarray,
    v: np.ndarray,
    drift_out: np.ndarray,
) -> None:
    """:func:`frame_jacobians` and :func:`frame_drifts` in one call (one dispatch less)."""
    frame_jacobians(Jw, poses, jac_fids, jac_masks, jac_out)
    frame_drifts(Jw, dJ, poses, drift_fids, drift_masks, v, drift_out)


@njit
def frame_drifts(
    Jw: np.ndarray,
    dJ: np.ndarray,
    poses: np.ndarray,
    fids: np.ndarray,
    masks: np.ndarray,
    v: np.ndarray,
    out: np.ndarray,
) -> None:
    """Classical accelerations (k, 6) at zero joint acceleration of frames ``fids``.

    World axes, LOCAL_WORLD_ALIGNED like Pinocchio's ``getFrameClassicalAcceleration``:
    with the support's spatial velocity ``(v_o, w) = J v`` and acceleration
    ``(a_o, al) = dJ v`` at the origin, the frame origin ``p`` accelerates at
    ``a_o + al x p + w x (v_o + w x p)`` and turns at ``al``.
    """
    nv = v.shape[0]
    for f in range(fids.shape[0]):
        vo0 = vo1 = vo2 = w0 = w1 = w2 = ao0 = ao1 = ao2 = al0 = al1 = al2 = 0.0
        for j in range(nv):
            if masks[f, j] == 0.0:
                continue
            vj = v[j]
            vo0 += Jw[0, j] * vj
            vo1 += Jw[1, j] * vj
            vo2 += Jw[2, j] * vj
            w0 += Jw[3, j] * vj
            w1 += Jw[4, j] * vj
            w2 += Jw[5, j] * vj
            ao0 += dJ[0, j] * vj
            ao1 += dJ[1, j] * vj
            ao2 += dJ[2, j] * vj
            al0 += dJ[3, j] * vj
            al1 += dJ[4, j] * vj
            al2 += dJ[5, j] * vj
        px, py, pz = poses[fids[f], 9], poses[fids[f], 10], poses[fids[f], 11]
        pd0 = vo0 + (w1 * pz - w2 * py)
        pd1 = vo1 + (w2 * px - w0 * pz)
        pd2 = vo2 + (w0 * py - w1 * px)
        out[f, 0] = ao0 + (al1 * pz - al2 * py) + (w1 * pd2 - w2 * pd1)
        out[f, 1] = ao1 + (al2 * px - al0 * pz) + (w2 * pd0 - w0 * pd2)
        out[f, 2] = ao2 + (al0 * py - al1 * px) + (w0 * pd1 - w1 * pd0)
        out[f, 3] = al0
        out[f, 4] = al1
        out[f, 5] = al2


@njit
def horner(c: np.ndarray, tau: float) -> tuple[float, float, float]:
    """Position, velocity and acceleration at ``tau`` of the quintic ``c`` (6,).

    The Horner forms of ``_quintic.evaluate_columns``.
    """
    a0, a1, a2, a3, a4, a5 = c[0], c[1], c[2], c[3], c[4], c[5]
    p = a0 + tau * (a1 + tau * (a2 + tau * (a3 + tau * (a4 + tau * a5))))
    v = a1 + tau * (2.0 * a2 + tau * (3.0 * a3 + tau * (4.0 * a4 + tau * 5.0 * a5)))
    a = 2.0 * a2 + tau * (6.0 * a3 + tau * (12.0 * a4 + tau * 20.0 * a5))
    return p, v, a


@njit
def _piece_eval(starts: np.ndarray, coefs: np.ndarray, t: float, out: np.ndarray, c0: int) -> None:
    """Evaluate the piecewise quintic columns ``coefs`` (k, cols, 6) at ``t`` into ``out``.

    The piece is the last one starting at or before ``t`` (the first one before them
    all); column ``c`` goes to ``out[:, c0 + c]`` (position, velocity, acceleration).
    """
    k = starts.shape[0] - 1
    while k > 0 and starts[k] > t:
        k -= 1
    tau = t - starts[k]
    for c in range(coefs.shape[1]):
        out[0, c0 + c], out[1, c0 + c], out[2, c0 + c] = horner(coefs[k, c], tau)


@njit
def swing_eval(
    h_starts: np.ndarray,
    h_coefs: np.ndarray,
    v_starts: np.ndarray,
    v_coefs: np.ndarray,
    t: float,
    out: np.ndarray,
) -> None:
    """Write a swing's position, velocity and acceleration rows (3, 3) at ``t`` [s].

    Horizontal (x, y) from the pieces ``h_*``, vertical (z) from ``v_*``.
    """
    _piece_eval(h_starts, h_coefs, t, out, 0)
    _piece_eval(v_starts, v_coefs, t, out, 2)


@njit
def id_assemble(
    M: np.ndarray,
    nle: np.ndarray,
    poses: np.ndarray,
    Jb: np.ndarray,
    jrow: np.ndarray,
    Db: np.ndarray,
    drow: np.ndarray,
    plan: np.ndarray,
    params: np.ndarray,
    post_err: np.ndarray,
    sv: np.ndarray,
    sq: np.ndarray,
    base_vt: np.ndarray,
    J: np.ndarray,
    ref: np.ndarray,
    w: np.ndarray,
    H: np.ndarray,
    g: np.ndarray,
    cfid: np.ndarray,
    cpar: np.ndarray,
    nb: int,
    act: np.ndarray,
    n_tau: int,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    jl: np.ndarray,
    iv: np.ndarray,
    iq: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    bb_row: int,
    bb_fid: int,
    bb_fids: np.ndarray,
    bb_masks: np.ndarray,
    bb_P: np.ndarray,
    bb_dz: np.ndarray,
    Jw: np.ndarray,
    dJ: np.ndarray,
    sp_row: int,
    com: np.ndarray,
    vcom: np.ndarray,
    acom: np.ndarray,
    Jcom: np.ndarray,
    v: np.ndarray,
    q: np.ndarray,
    post_q: np.ndarray,
    tau_max: np.ndarray,
    reg: float,
    force_w: float,
    force_share: float,
    bb_lo: np.ndarray,
    bb_hi: np.ndarray,
    bb_h: float,
    sp_fids: np.ndarray,
    sp_pts: np.ndarray,
    sp_margin: float,
    sp_h: float,
) -> None:
    """Build the inverse-dynamics QP in one call: what ``InverseDynamicsQP.build`` does.

    Tasks (``plan`` rows: kind, frame id, first frame row, stack row, dim, offset into
    ``params``; kind 1 a frame task, 2 the base task, 3 the posture task, 0 a task whose
    rows the caller filled): each kind's reference kernel, then the objective. ``params``
    holds each task's weight, kp, kd, target velocity and acceleration (dim each), then
    for kinds 1 and 2 the target position (3) and rotation (9, column-major), for kind 2
    the world target velocity (6). Frame Jacobians and drifts are rows ``jrow[fid]`` of
    ``Jb`` and ``drow[fid]`` of ``Db``. Then the force objective (``force_w`` < 0: no
    force task), the contact rows (``cpar`` per contact: kd, fmin, fmax, force scale),
    the floating-base and torque-limit rows, the normal-force bounds and the joint-limit
    box (``jl``: vmax, q_lo, q_hi over nv, then horizon, dt, on; off: unbounded).
    The posture error is ``post_err``, or, when ``post_q`` (the posture target) is given,
    ``post_q - q`` over the 1-dof joints (velocity index ``sv``, configuration index
    ``sq``), which is ``pinocchio.difference`` on such joints. ``bb_row`` >= 0: the
    :class:`BaseBounds` rows there (:func:`base_bounds_from_poses`); ``sp_row`` >= 0: the
    :class:`SupportPolygon` rows of the feet ``sp_fids`` there (:func:`support_rows`).
    The arguments up to ``Jcom`` stay the same objects for a QP structure (the caller
    keeps them in one tuple); those from ``v`` on change every tick.
    """
    nv = v.shape[0]
    if post_q.shape[0]:
        for k in range(sv.shape[0]):
            post_err[sv[k] - nb] = post_q[sq[k]] - q[sq[k]]
    R_t = np.empty((3, 3))
    for t in range(plan.shape[0]):
        kind, fid, r0, m, d, o = (
            plan[t, 0],
            plan[t, 1],
            plan[t, 2],
            plan[t, 3],
            plan[t, 4],
            plan[t, 5],
        )
        for i in range(d):
            w[m + i] = params[o + i]
        kp = params[o + d : o + 2 * d]
        kd = params[o + 2 * d : o + 3 * d]
        vt = params[o + 3 * d : o + 4 * d]
        aff = params[o + 4 * d : o + 5 * d]
        if kind == 1 or kind == 2:
            p0 = o + 5 * d
            p_t = params[p0 : p0 + 3]
            for i in range(3):
                for j in range(3):
                    R_t[i, j] = params[p0 + 3 + i + 3 * j]
            Jf, dr = Jb[jrow[fid]], Db[drow[fid]]
            if kind == 1:
                frame_reference(Jf, dr, v, p_t, R_t, poses, fid, kp, kd, vt, aff, r0, J, ref, m)
            else:
                vw = params[p0 + 12 : p0 + 18]
                base_reference(Jf, dr, v, p_t, R_t, poses, fid, kp, kd, vw, aff, J, ref, m, base_vt)
        elif kind == 3:
            posture_reference(post_err, v, nb, kp, kd, vt, aff, J, ref, m)
    objective(J, ref, w, reg, H, g)
    nc = cfid.shape[0]
    for i in range(nc):
        k = nv + 3 * i
        for r in range(3):
            H[k + r, k + r] = reg + (force_w if force_w >= 0.0 else 0.0)
        g[k] = g[k + 1] = 0.0
        g[k + 2] = -(force_w * force_share) if force_w >= 0.0 else 0.0
        fid = cfid[i]
        contact_rows(Jb[jrow[fid]], Db[drow[fid]], v, cpar[i, 0], A, b, nb + 3 * i)
        fmax = cpar[i, 2] * cpar[i, 3]
        lo[5 * i + 4] = min(cpar[i, 1], fmax)
        hi[5 * i + 4] = fmax
    dynamics_rows(M, nle, nb, 3 * nc, act, tau_max, A, b, C, lo, hi, 5 * nc, n_tau)
    if jl[3 * nv + 2] != 0.0:
        joint_limit_bounds(
            v,
            q,
            jl[:nv],
            jl[nv : 2 * nv],
            jl[2 * nv : 3 * nv],
            iv,
            iq,
            jl[3 * nv],
            jl[3 * nv + 1],
            lb,
            ub,
        )
    else:
        for j in range(nv):
            lb[j] = -np.inf
            ub[j] = np.inf
    if bb_row >= 0:
        base_bounds_from_poses(
            poses,
            bb_fid,
            bb_fids,
            Jb[jrow[bb_fid]],
            Db[drow[bb_fid]],
            Jw,
            dJ,
            bb_masks,
            v,
            bb_h,
            bb_lo,
            bb_hi,
            bb_P,
            bb_dz,
            C,
            lo,
            hi,
            bb_row,
        )
    if sp_row >= 0:
        gather_xy(poses, sp_fids, sp_pts)
        support_rows(sp_pts, com, vcom, acom, Jcom, sp_margin, sp_h, C, lo, hi, sp_row)


# ------------------------------------------------------------------ packed arguments
# numba checks the type of every argument at each call, ~0.2-0.4 us per array here: a
# kernel given ~50 arrays spends more on that than on its work. The arguments that stay
# the same objects for many calls travel instead as one int64 table of their addresses
# and shapes (:func:`pack`, which checks each one's dtype and layout against a spec), and
# the kernel views them again (``_d1`` ... below) with that dtype and layout.

#: spec code -> (dtype, ndim, memory order) of a packed array; ``n``: a Python int
_PACK_SPECS = {
    "d1": (np.float64, 1, "C"),
    "dC": (np.float64, 2, "C"),
    "dF": (np.float64, 2, "F"),
    "d3": (np.float64, 3, "C"),
    "i1": (np.int64, 1, "C"),
    "iC": (np.int64, 2, "C"),
    "i4": (np.int32, 1, "C"),
}
_SLOT = 4  # int64 entries per packed argument: address (or the int), then up to 3 dims

try:
    import numba as _numba
    from numba.core import cgutils as _cgutils
    from numba.core import types as _types
    from numba.extending import intrinsic as _intrinsic

    from wbc_qp._compiled import AVAILABLE as _PACKABLE
except ImportError:  # pragma: no cover - numba is a dependency
    _PACKABLE = False

if _PACKABLE:

    @_intrinsic
    def _ptr(typingctx, addr):  # noqa: ARG001 - numba's intrinsic signature
        """Return the address ``addr`` (an int64) as a void pointer, for ``numba.carray``."""

        def codegen(context, builder, signature, args):  # noqa: ARG001
            return builder.inttoptr(args[0], _cgutils.voidptr_t)

        return _types.voidptr(addr), codegen

    @_intrinsic
    def _call_c3(typingctx, fn, a, b, c):  # noqa: ARG001 - numba's intrinsic signature
        """Call the C function at address ``fn``, ``void f(int64, int64, int64)``."""
        from llvmlite import ir as _ir

        def codegen(context, builder, signature, args):  # noqa: ARG001
            i64 = _ir.IntType(64)
            fnty = _ir.FunctionType(_ir.VoidType(), [i64, i64, i64])
            builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])
            return context.get_dummy_value()

        return _types.none(fn, a, b, c), codegen

    @njit
    def daqp_direct(
        quadprog: int,
        prob: np.ndarray,
        res: np.ndarray,
        H: np.ndarray,
        g: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        lb: np.ndarray,
        ub: np.ndarray,
        big: float,
        S: np.ndarray,
        upper: np.ndarray,
        lower: np.ndarray,
        sense: np.ndarray,
        E: np.ndarray,
        Ei: np.ndarray,
        x: np.ndarray,
    ) -> float:
        """Stack, solve with DAQP's C ``daqp_quadprog`` (at ``quadprog``), check; one call.

        ``prob`` (int64, >= 16) and ``res`` (int64, >= 8; more leaves room for fields a
        later DAQP may add) are the C structs
        ``DAQPProblem`` and ``DAQPResult`` as raw memory: the problem's sizes and array
        addresses are written in the layout DAQP has had since its first releases (the
        fields after ``sense`` zero: no hierarchy, a plain QP), default settings. The
        answer goes to ``x``; ``res`` holds DAQP's exit flag and iterations (int32 words 8
        and 9). Returns the constraint violation of ``x`` (:func:`violation`), inf when
        DAQP did not report optimal.

        With a workspace ``E``, ``Ei`` (:func:`eq_workspace_sizes`; empty: none), the
        equality rows are eliminated first (:func:`eq_reduce`) and DAQP solves the
        smaller, inequality-only problem; the answer is mapped back (:func:`eq_recover`)
        and checked on the original rows. Where the elimination finds ``A`` rank-deficient
        the full problem goes to DAQP as it is.
        """
        if E.shape[0] > 0:
            rows = eq_reduce(H, g, A, b, C, lo, hi, lb, ub, big, E, Ei)
            if rows >= 0:
                n, k = x.shape[0], x.shape[0] - A.shape[0]
                Hr, gr, Sr, up, lw, y = eq_views(n, A.shape[0], C.shape[0], E)
                sense_r = Ei[EQ_SENSE * n + A.shape[0] + 1 :]
                for i in range(sense_r.shape[0]):
                    sense_r[i] = 0
                _daqp_call(quadprog, prob, res, k, k + rows, Hr, gr, Sr, up, lw, sense_r, y)
                if res.view(np.int32)[8] != 1:
                    return math.inf
                eq_recover(E, Ei, n, A.shape[0], C.shape[0], y, x)
                return violation(A, b, C, lo, hi, lb, ub, x)
        daqp_stack(A, b, C, lo, hi, lb, ub, big, S, upper, lower)
        _daqp_call(quadprog, prob, res, x.shape[0], upper.shape[0], H, g, S, upper, lower,
                   sense, x)  # fmt: skip
        if res.view(np.int32)[8] != 1:
            return math.inf
        return violation(A, b, C, lo, hi, lb, ub, x)

    @njit
    def _daqp_call(
        quadprog: int,
        prob: np.ndarray,
        res: np.ndarray,
        n: int,
        m: int,
        H: np.ndarray,
        g: np.ndarray,
        S: np.ndarray,
        upper: np.ndarray,
        lower: np.ndarray,
        sense: np.ndarray,
        x: np.ndarray,
    ) -> None:
        """Call ``daqp_quadprog`` on ``lower <= [I; S] x <= upper`` (``n`` bounds, ``m`` in all)."""
        for i in range(prob.shape[0]):
            prob[i] = 0
        for i in range(res.shape[0]):
            res[i] = 0
        words = prob.view(np.int32)
        words[0], words[1], words[2] = n, m, n
        prob[2], prob[3] = H.ctypes.data, g.ctypes.data
        prob[4], prob[5], prob[6] = S.ctypes.data, upper.ctypes.data, lower.ctypes.data
        prob[7] = sense.ctypes.data
        res[0] = x.ctypes.data  # the dual answer is not asked for (lam NULL)
        _call_c3(quadprog, res.ctypes.data, prob.ctypes.data, 0)

    @njit
    def _d1(t: np.ndarray, k: int) -> np.ndarray:
        return _numba.carray(_ptr(t[_SLOT * k]), (t[_SLOT * k + 1],), np.float64)

    @njit
    def _dC(t: np.ndarray, k: int) -> np.ndarray:
        s = _SLOT * k
        return _numba.carray(_ptr(t[s]), (t[s + 1], t[s + 2]), np.float64)

    @njit
    def _dF(t: np.ndarray, k: int) -> np.ndarray:
        s = _SLOT * k
        return _numba.farray(_ptr(t[s]), (t[s + 1], t[s + 2]), np.float64)

    @njit
    def _d3(t: np.ndarray, k: int) -> np.ndarray:
        s = _SLOT * k
        return _numba.carray(_ptr(t[s]), (t[s + 1], t[s + 2], t[s + 3]), np.float64)

    @njit
    def _i1(t: np.ndarray, k: int) -> np.ndarray:
        return _numba.carray(_ptr(t[_SLOT * k]), (t[_SLOT * k + 1],), np.int64)

    @njit
    def _iC(t: np.ndarray, k: int) -> np.ndarray:
        s = _SLOT * k
        return _numba.carray(_ptr(t[s]), (t[s + 1], t[s + 2]), np.int64)

    @njit
    def _i4(t: np.ndarray, k: int) -> np.ndarray:
        return _numba.carray(_ptr(t[_SLOT * k]), (t[_SLOT * k + 1],), np.int32)

    @njit
    def positive_mask(t: np.ndarray) -> int:
        """Bit ``k`` set when the ``k``-th vector packed in ``t`` has an entry > 0."""
        mask = 0
        for k in range(t.shape[0] // _SLOT):
            a = _d1(t, k)
            for i in range(a.shape[0]):
                if a[i] > 0:
                    mask |= 1 << k
                    break
        return mask

    #: the kinds of :func:`daqp_direct`'s arguments but ``big`` (:func:`daqp_direct_packed`)
    DAQP_DIRECT_SPEC = "n i1 i1 dC d1 dC d1 dC d1 d1 d1 d1 dC d1 d1 i4 d1 i4"

    @njit
    def daqp_direct_packed(t: np.ndarray, big: float, x: np.ndarray) -> float:
        """:func:`daqp_direct` with its arguments but ``big`` and ``x`` in the table ``t``."""
        return daqp_direct(
            t[0],
            _i1(t, 1),
            _i1(t, 2),
            _dC(t, 3),
            _d1(t, 4),
            _dC(t, 5),
            _d1(t, 6),
            _dC(t, 7),
            _d1(t, 8),
            _d1(t, 9),
            _d1(t, 10),
            _d1(t, 11),
            big,
            _dC(t, 12),
            _d1(t, 13),
            _d1(t, 14),
            _i4(t, 15),
            _d1(t, 16),
            _i4(t, 17),
            x,
        )

    @njit
    def gather(t: np.ndarray, out: np.ndarray) -> None:
        """Concatenate the float64 vectors packed in ``t`` (all ``d1``) into ``out``."""
        pos = 0
        for k in range(t.shape[0] // _SLOT):
            a = _d1(t, k)
            for i in range(a.shape[0]):
                out[pos + i] = a[i]
            pos += a.shape[0]

    @njit
    def _n(t: np.ndarray, k: int) -> int:
        return t[_SLOT * k]


def pack(spec: str, values: tuple) -> np.ndarray | None:
    """Return the int64 table of ``values`` for a packed kernel, or None if one does not fit.

    ``spec`` names each value's kind (space-separated :data:`_PACK_SPECS` codes, ``n`` for
    an int). None (the caller passes the values one by one instead) when numba is missing
    or a value's dtype, dimensions or memory order is not its code's: the kernel would
    read it wrongly. The table holds addresses, not references: the caller keeps
    ``values`` alive, and unchanged in shape, for as long as it uses the table.
    """
    codes = spec.split()
    if not _PACKABLE or len(codes) != len(values):
        return None
    tab = np.zeros(_SLOT * len(codes), dtype=np.int64)
    for k, (code, val) in enumerate(zip(codes, values, strict=True)):
        s = _SLOT * k
        if code == "n":
            if not isinstance(val, (int, np.integer)):
                return None
            tab[s] = int(val)
            continue
        dtype, ndim, order = _PACK_SPECS[code]
        if not (
            isinstance(val, np.ndarray)
            and val.dtype == dtype
            and val.ndim == ndim
            and (val.flags.c_contiguous if order == "C" else val.flags.f_contiguous)
        ):
            return None
        tab[s] = val.ctypes.data
        tab[s + 1 : s + 1 + ndim] = val.shape
    return tab


class PackedTable:
    """A :func:`pack` table kept while its values stay the same objects.

    For a kernel that reads arrays through their addresses: :meth:`get` returns the table
    of ``values``, made again when one of them is another object than last call, or None
    (the caller passes them one by one) when they do not pack, or when they were new at
    each of the last ``max_misses`` calls (copies every call: packing would only cost).

    Args:
        spec: :func:`pack`'s codes; None: every value a float vector (``d1``).
        max_misses: calls in a row with new values after which none is packed until the
            values stay the same again.
    """

    __slots__ = ("_spec", "_values", "_table", "_misses", "_unpackable", "max_misses")

    def __init__(self, spec: str | None = None, max_misses: int = 3) -> None:
        self._spec, self.max_misses = spec, max_misses
        self._values: tuple | list | None = None
        self._table: np.ndarray | None = None
        self._misses = 0
        self._unpackable = False

    def get(self, values: tuple | list) -> np.ndarray | None:
        """Return the table for ``values`` (it keeps them alive), or None (see the class)."""
        last = self._values
        if last is not None and len(last) == len(values) and all(map(operator.is_, values, last)):
            self._misses = 0
            if self._table is None and not self._unpackable:
                self._pack(values)
            return self._table
        self._values = values
        self._misses += 1
        if self._misses > self.max_misses:
            self._table = None
        else:
            self._pack(values)
        return self._table

    def _pack(self, values: tuple | list) -> None:
        spec = self._spec or " ".join(["d1"] * len(values))
        self._table = pack(spec, tuple(values))
        self._unpackable = self._table is None


#: the kinds of ``id_assemble``'s arguments up to ``Jcom`` (:func:`id_assemble_packed`'s table)
ID_ASSEMBLE_SPEC = (
    "dF d1 dC d3 i1 dC i1 iC d1 d1 i1 i1 d1 dC d1 d1 dC d1 i1 dC n i1 n dC d1 dC d1 d1 d1 "
    "i1 i1 d1 d1 n n i1 dC dC d1 dF dF n d1 d1 d1 dF"
)

if _PACKABLE:

    @njit
    def id_assemble_packed(t: np.ndarray, *per_tick) -> None:
        """:func:`id_assemble` with its arguments up to ``Jcom`` in the table ``t``.

        ``t``: :func:`pack` of them with :data:`ID_ASSEMBLE_SPEC`; ``per_tick``: the
        arguments from ``v`` on, as :func:`id_assemble` takes them. The same numbers.
        """
        id_assemble(
            _dF(t, 0),
            _d1(t, 1),
            _dC(t, 2),
            _d3(t, 3),
            _i1(t, 4),
            _dC(t, 5),
            _i1(t, 6),
            _iC(t, 7),
            _d1(t, 8),
            _d1(t, 9),
            _i1(t, 10),
            _i1(t, 11),
            _d1(t, 12),
            _dC(t, 13),
            _d1(t, 14),
            _d1(t, 15),
            _dC(t, 16),
            _d1(t, 17),
            _i1(t, 18),
            _dC(t, 19),
            _n(t, 20),
            _i1(t, 21),
            _n(t, 22),
            _dC(t, 23),
            _d1(t, 24),
            _dC(t, 25),
            _d1(t, 26),
            _d1(t, 27),
            _d1(t, 28),
            _i1(t, 29),
            _i1(t, 30),
            _d1(t, 31),
            _d1(t, 32),
            _n(t, 33),
            _n(t, 34),
            _i1(t, 35),
            _dC(t, 36),
            _dC(t, 37),
            _d1(t, 38),
            _dF(t, 39),
            _dF(t, 40),
            _n(t, 41),
            _d1(t, 42),
            _d1(t, 43),
            _d1(t, 44),
            _dF(t, 45),
            *per_tick,
        )

    #: the kinds of :func:`arm_tick`'s torque table: ``M``, ``nle``, the contact rows, the
    #: actuated dofs, the EE Jacobian, its columns, the EE target velocity, the joint
    #: friction, the feed-forward and its dofs
    ARM_TAIL_SPEC = "dF d1 dC i1 dC i1 d1 d1 d1 i1"

    #: the kinds of :func:`frame_batches`' arguments but ``v`` (:func:`frame_batches_packed`)
    FRAME_BATCHES_SPEC = "dF dF dC i1 dC d3 i1 dC dC"

    @njit
    def frame_batches_packed(t: np.ndarray, v: np.ndarray) -> None:
        """:func:`frame_batches` with its arguments but ``v`` in the table ``t``."""
        frame_batches(
            _dF(t, 0), _dF(t, 1), _dC(t, 2), _i1(t, 3), _dC(t, 4), _d3(t, 5), _i1(t, 6),
            _dC(t, 7), v, _dC(t, 8),
        )  # fmt: skip

    #: the kinds of :func:`arm_tick`'s table: the frame batches' table, the weights', the
    #: gather table, the parameters, the QP build's table, the joint-limit box, DAQP's
    #: table, the torque table (:data:`ARM_TAIL_SPEC`), the integral's table
    #: (:data:`ARM_INTEGRAL_SPEC`)
    ARM_TICK_SPEC = "i1 i1 i1 d1 i1 d1 i1 i1 i1"
    #: the kinds of :func:`pose_integral`'s arrays (target position and rotation, the
    #: poses, the feed-forward, the integral, the acceleration out)
    ARM_INTEGRAL_SPEC = "d1 d1 dC d1 d1 d1"

    @njit
    def arm_tick(
        t: np.ndarray,
        run_fb: bool,
        mask: int,
        v: np.ndarray,
        q: np.ndarray,
        post_q: np.ndarray,
        tau_max: np.ndarray,
        reg: float,
        jl_on: bool,
        horizon: float,
        jl_dt: float,
        big: float,
        x: np.ndarray,
        damping: np.ndarray,
        friction_on: bool,
        friction_velocity: float,
        ki: float,
        fid: int,
        dt: float,
        limit: float,
        tau_qp: np.ndarray,
        tau: np.ndarray,
    ) -> float:
        """Run a fixed-base arm's whole compiled tick after the Pinocchio update, one call.

        The kernels the tick otherwise calls one by one, in the same order on the same
        arrays (so the same numbers), their arrays in the tables of ``t``
        (:data:`ARM_TICK_SPEC`): the robot's deferred :func:`frame_batches_packed` (when
        ``run_fb``), the enabled-task check (returns -1 when :func:`positive_mask` of the
        weights is not ``mask``: the caller builds the QP itself then; nothing else has
        run), with ``ki`` > 0 the EE pose integral (:func:`pose_integral`), :func:`gather`
        of the tasks' parameters, the joint-limit box's per-tick entries, :func:`id_assemble_packed`
        (no contacts, no extra rows), :func:`daqp_direct_packed` into ``x``, then, when
        DAQP reported optimal, :func:`id_torques` into ``tau_qp``, :func:`arm_friction`
        (or zero) into the feed-forward and :func:`finish_torques` of a copy into
        ``tau``. Returns :func:`daqp_direct`'s violation (inf: DAQP did not report
        optimal; the torques are then not computed).
        """
        if run_fb:
            frame_batches_packed(_i1(t, 0), v)
        if positive_mask(_i1(t, 1)) != mask:
            return -1.0
        if ki > 0.0:
            ti = _i1(t, 8)
            pose_integral(
                _d1(ti, 0), _d1(ti, 1), _dC(ti, 2), fid, dt, limit, ki, _d1(ti, 3),
                _d1(ti, 4), _d1(ti, 5),
            )  # fmt: skip
        gather(_i1(t, 2), _d1(t, 3))
        nv = v.shape[0]
        jl = _d1(t, 5)
        if jl_on:
            jl[3 * nv], jl[3 * nv + 1], jl[3 * nv + 2] = horizon, jl_dt, 1.0
        else:
            jl[3 * nv + 2] = 0.0
        no_q = np.zeros(0)
        id_assemble_packed(
            _i1(t, 4), v, q, post_q, tau_max, reg, -1.0, 0.0, no_q, no_q, 1.0,
            np.zeros(0, dtype=np.int64), np.zeros((0, 2)), 0.0, 1.0,
        )  # fmt: skip
        viol = daqp_direct_packed(_i1(t, 6), big, x)
        if viol == math.inf:
            return viol
        tail = _i1(t, 7)
        act, ff = _i1(tail, 3), _d1(tail, 8)
        id_torques(_dF(tail, 0), _d1(tail, 1), _dC(tail, 2), x, act, tau_qp)
        if friction_on:
            arm_friction(
                _dC(tail, 4), _i1(tail, 5), _d1(tail, 6), _d1(tail, 7), 1e-4, ff,
                _i1(tail, 9), friction_velocity,
            )  # fmt: skip
        else:
            for i in range(ff.shape[0]):
                ff[i] = 0.0
        for i in range(tau.shape[0]):
            tau[i] = tau_qp[i]
        finish_torques(tau, damping, v, act, ff, tau_max)
        return viol

    #: the kinds of :func:`legged_tick`'s table: the weights' table, the gather table,
    #: the parameters, the QP build's table, the joint-limit box, DAQP's table, the
    #: torque table (:data:`LEGGED_TAIL_SPEC`), the base task's table (its target
    #: velocity and the build's, :data:`LEGGED_BASE_SPEC`; empty: no base task)
    LEGGED_TICK_SPEC = "i1 i1 d1 i1 d1 i1 i1 i1"
    #: :func:`legged_torques`' arrays but ``x``, ``v``, ``tau_max`` and ``tau``, the
    #: contact rows as the equality matrix ``A`` and their first row (they are
    #: ``A[row:, :nv]``)
    LEGGED_TAIL_SPEC = "dF d1 dC i1 dC i1 d1 d1 d1 i1 d1 n"
    LEGGED_BASE_SPEC = "d1 d1"

    @njit
    def legged_tick(
        t: np.ndarray,
        mask: int,
        v: np.ndarray,
        q: np.ndarray,
        post_q: np.ndarray,
        tau_max: np.ndarray,
        reg: float,
        force_w: float,
        force_share: float,
        bb_lo: np.ndarray,
        bb_hi: np.ndarray,
        bb_h: float,
        sp_fids: np.ndarray,
        sp_pts: np.ndarray,
        sp_margin: float,
        sp_h: float,
        jl_on: bool,
        horizon: float,
        jl_dt: float,
        big: float,
        x: np.ndarray,
        tau: np.ndarray,
    ) -> float:
        """Build, solve and turn into torques a legged robot's QP, one call.

        The kernels the walking controller's tick otherwise calls one by one after its
        locomotion reference, in the same order on the same arrays (so the same
        numbers), their arrays in the tables of ``t`` (:data:`LEGGED_TICK_SPEC`): the
        enabled-task check (returns -1 when :func:`positive_mask` of the weights is not
        ``mask``: the caller builds the QP itself then; nothing else has run),
        :func:`gather` of the tasks' parameters, the joint-limit box's per-tick entries,
        :func:`id_assemble_packed` (its per-tick arguments as the build passes them),
        the base task's velocity target from the build, :func:`daqp_direct_packed` into
        ``x``, then, when DAQP reported optimal, :func:`legged_torques` into ``tau``.
        Returns :func:`daqp_direct`'s violation (inf: DAQP did not report optimal).
        """
        if positive_mask(_i1(t, 0)) != mask:
            return -1.0
        gather(_i1(t, 1), _d1(t, 2))
        nv = v.shape[0]
        jl = _d1(t, 4)
        if jl_on:
            jl[3 * nv], jl[3 * nv + 1], jl[3 * nv + 2] = horizon, jl_dt, 1.0
        else:
            jl[3 * nv + 2] = 0.0
        id_assemble_packed(
            _i1(t, 3), v, q, post_q, tau_max, reg, force_w, force_share, bb_lo, bb_hi, bb_h,
            sp_fids, sp_pts, sp_margin, sp_h,
        )  # fmt: skip
        tb = _i1(t, 7)
        if tb.shape[0]:
            vt, built = _d1(tb, 0), _d1(tb, 1)
            for i in range(vt.shape[0]):
                vt[i] = built[i]
        viol = daqp_direct_packed(_i1(t, 5), big, x)
        if viol == math.inf:
            return viol
        tail = _i1(t, 6)
        M = _dF(tail, 0)
        Jc = _dC(tail, 2)[_n(tail, 11) :, : M.shape[0]]
        legged_torques(
            M, _d1(tail, 1), Jc, x, _i1(tail, 3), _dC(tail, 4), _i1(tail, 5), _d1(tail, 6),
            _d1(tail, 7), 1e-3, _d1(tail, 8), _i1(tail, 9), _d1(tail, 10), v, tau_max, tau,
        )  # fmt: skip
        return viol
