"""The in-place (workspace) QP assembly builds the same matrices as a plain one."""

import mujoco
import numpy as np

from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp.formulations import InverseDynamicsQP
from wbc_qp.formulations.qp_problem import QPProblem


def _reference_build(form: InverseDynamicsQP, active) -> QPProblem:
    """The straightforward assembly (fresh arrays, stacked task rows), for comparison."""
    robot = form.robot
    nv = robot.nv
    contacts = [form.contacts[a] for a in active]
    nc = len(contacts)
    n = nv + 3 * nc
    H = np.zeros((n, n))
    g = np.zeros(n)
    rows = [t.acceleration_reference(robot) + (t.weight,) for t in form.tasks if t.enabled]
    if rows:
        J = np.vstack([r[0] for r in rows])
        ref = np.concatenate([r[1] for r in rows])
        w = np.concatenate([r[2] for r in rows])
        WJ = w[:, None] * J
        H[:nv, :nv] = J.T @ WJ
        g[:nv] = -WJ.T @ ref
    H[np.diag_indices(n)] += form.regularization
    if form.force_task is not None and form.force_task.enabled and nc:
        wf = form.force_task.weight
        for i, c in enumerate(contacts):
            s = slice(nv + 3 * i, nv + 3 * i + 3)
            H[s, s] += wf * np.eye(3)
            g[s] -= wf * form.force_task.reference(c.name, nc)
    Jc = np.zeros((3 * nc, nv))
    rhs_c = np.zeros(3 * nc)
    for i, c in enumerate(contacts):
        Jc[3 * i : 3 * i + 3], rhs_c[3 * i : 3 * i + 3] = c.acceleration_rows(robot)
    nb = robot.n_base
    A = np.zeros((nb + 3 * nc, n))
    b = np.zeros(nb + 3 * nc)
    A[:nb, :nv] = robot.M[:nb]
    A[:nb, nv:] = -Jc[:, :nb].T
    b[:nb] = -robot.nle[:nb]
    A[nb:, :nv] = Jc
    b[nb:] = rhs_c
    idx = robot.actuated_v
    n_tau = robot.na
    extra = [c.rows(robot) for c in form.inequalities]
    n_in = 5 * nc + n_tau + sum(e[0].shape[0] for e in extra)
    C = np.zeros((n_in, n))
    lo = np.zeros(n_in)
    hi = np.zeros(n_in)
    r0 = 5 * nc + n_tau
    for C_a, lo_e, hi_e in extra:
        k = C_a.shape[0]
        C[r0 : r0 + k, :nv] = C_a
        lo[r0 : r0 + k], hi[r0 : r0 + k] = lo_e, hi_e
        r0 += k
    for i, c in enumerate(contacts):
        r = slice(5 * i, 5 * i + 5)
        C[r, nv + 3 * i : nv + 3 * i + 3] = c.friction_matrix
        fmax = c.fmax * c.force_scale
        lo[r] = [-np.inf] * 4 + [min(c.fmin, fmax)]
        hi[r] = [0.0] * 4 + [fmax]
    r = slice(5 * nc, 5 * nc + n_tau)
    C[r, :nv] = robot.M[idx]
    C[r, nv:] = -Jc[:, idx].T
    lo[r] = -robot.tau_max[idx] - robot.nle[idx]
    hi[r] = robot.tau_max[idx] - robot.nle[idx]
    lb = np.full(n, -np.inf)
    ub = np.full(n, np.inf)
    lb[:nv], ub[:nv] = form.joint_limits.bounds(robot)
    return QPProblem(H, g, A, b, C, lo, hi, lb, ub, key=tuple(active))


def _assert_same(p: QPProblem, ref: QPProblem) -> None:
    assert p.key == ref.key
    for name in ("H", "g", "A", "b", "C", "l", "u", "lb", "ub"):
        x, y = getattr(p, name), getattr(ref, name)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(np.isinf(x), np.isinf(y), err_msg=name)
        finite = np.isfinite(y)
        np.testing.assert_allclose(x[finite], y[finite], rtol=1e-12, atol=1e-10, err_msg=name)


def _standing():
    """The plane scene at its standing keyframe and a controller for it."""
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return model, data, B1Z1WholeBodyController(model)


def test_in_place_build_matches_plain_assembly_while_walking_and_standing():
    model, data, wbc = _standing()
    ctrl = wbc.controller
    form = ctrl.qp
    build = form.build
    checked = set()

    def checking_build(active=None, copy=True):
        p = build(active, copy=copy)
        _assert_same(p, _reference_build(form, active))
        checked.add(p.key)
        return p

    form.build = checking_build
    for i in range(400):  # stand, then trot and turn
        ctrl.set_command(v_x=0.4 if i > 100 else 0.0, yaw_rate=0.5 if i > 100 else 0.0)
        assert wbc.step(data).status == "ok"
        mujoco.mj_step(model, data)
    assert len(checked) == 3  # four feet and both trot pairs


def test_copied_build_is_independent_of_later_builds():
    model, data, wbc = _standing()
    form = wbc.controller.qp
    first = form.build()
    saved = first.H.copy()
    wbc.step(data)
    mujoco.mj_step(model, data)
    wbc.step(data)
    form.build()
    np.testing.assert_array_equal(first.H, saved)


def test_torques_are_recovers_tau_on_both_paths():
    from wbc_qp import _compiled
    from wbc_qp.solvers import DaqpSolver

    model, data, wbc = _standing()
    wbc.step(data)  # one update at the standing state
    form = wbc.controller.qp
    sol = DaqpSolver().solve(form.build(("FL", "RR")))
    assert sol.ok
    tau = form.recover(sol.x).tau
    np.testing.assert_allclose(form.torques(sol.x), tau, rtol=1e-12, atol=1e-9)
    with _compiled.reference_path():
        np.testing.assert_allclose(form.torques(sol.x), tau, rtol=1e-12, atol=1e-9)
    assert np.abs(tau).max() > 1.0  # holding the robot up takes torque
