"""The fast paths of the wbc_qp core agree with their plain references."""

import numpy as np
import pinocchio as pin
import pytest

from robots import b1z1
from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.base_bounds import BaseBounds
from wbc_qp.constraints.support_polygon import SupportPolygon
from wbc_qp.exceptions import ConfigurationError
from wbc_qp.formulations.qp_problem import QPProblem
from wbc_qp.locomotion import SwingTrajectory, _quintic
from wbc_qp.model import RobotModel
from wbc_qp.solvers import DaqpSolver, QpsolversSolver
from wbc_qp.tasks import BaseTask, FrameTask
from wbc_qp.tasks.task import Task

KNEES = ("FL_calf", "FR_calf", "RL_calf", "RR_calf", "FL_thigh", "RR_thigh")


@pytest.fixture(scope="module")
def robot():
    return RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)


def _update(robot, seed):
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
    robot.update(q, rng.normal(size=robot.nv))
    return q, robot.v


@pytest.mark.parametrize("seed", [0, 1])
def test_update_matches_separate_pinocchio_calls(robot, seed):
    q, v = _update(robot, seed)
    m = robot.model
    d = m.createData()
    pin.crba(m, d, q)
    M = np.triu(d.M) + np.triu(d.M, 1).T
    np.testing.assert_allclose(robot.M, M, atol=1e-10)
    np.testing.assert_allclose(robot.nle, pin.nonLinearEffects(m, d, q, v), atol=1e-10)
    pin.centerOfMass(m, d, q, v, np.zeros(m.nv))
    np.testing.assert_allclose(robot.com(), d.com[0], atol=1e-12)
    np.testing.assert_allclose(robot.com_velocity(), d.vcom[0], atol=1e-12)
    np.testing.assert_allclose(robot.com_drift(), d.acom[0], atol=1e-10)
    Jcom = pin.jacobianCenterOfMass(m, d, q, False)
    np.testing.assert_allclose(robot.com_jacobian(), Jcom, atol=1e-12)
    # the drift read after the update is at zero joint acceleration
    pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
    fid = robot.frame_id("gripperStator")
    a = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).vector
    np.testing.assert_allclose(robot.frame_drift(fid), a, atol=1e-10)


def test_frame_poses_is_a_live_read_only_view_of_every_frame_placement(robot):
    poses = robot.frame_poses()
    assert poses is not None and poses.shape == (robot.model.nframes, 12)
    for seed in (0, 1):  # one view, current after each update
        _update(robot, seed)
        for fid in range(robot.model.nframes):
            placement = robot.frame_placement(fid)
            rotation = poses[fid, :9].reshape(3, 3, order="F")
            np.testing.assert_array_equal(rotation, placement.rotation)
            np.testing.assert_array_equal(poses[fid, 9:], placement.translation)
    assert robot.frame_poses() is poses
    with pytest.raises(ValueError):
        poses[0, 0] = 1.0


def test_batched_frame_jacobians_and_drifts_equal_pinocchio_at_every_update():
    robot = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    frames = [robot.frame_id(f) for f in ("trunk", "FL_foot", "RR_foot", "gripperStator")]
    frames.append(0)  # the universe frame: moved by no joint
    m, d = robot.model, robot.model.createData()
    for seed in range(4):  # the first update asks Pinocchio, the later ones the batch
        q, v = _update(robot, seed)
        pin.computeAllTerms(m, d, q, v)
        pin.updateFramePlacements(m, d)
        for fid in frames:
            J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            a = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).vector
            np.testing.assert_allclose(robot.frame_jacobian(fid), J, atol=1e-12)
            np.testing.assert_allclose(robot.frame_drift(fid), a, atol=1e-9)
    assert sorted(robot._batch_jac.fids.tolist()) == sorted(frames)
    robot.update_kinematics(q)  # Jacobians only: the drifts are refused, not stale
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    J = pin.getFrameJacobian(m, d, frames[3], pin.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(robot.frame_jacobian(frames[3]), J, atol=1e-12)
    with pytest.raises(ConfigurationError):
        robot.frame_drift(frames[3])


def test_frame_poses_keeps_pinocchio_data_alive():
    robot = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    _update(robot, 3)
    expected = robot.frame_placement(5).translation.copy()
    poses = robot.frame_poses()
    del robot
    import gc

    gc.collect()
    np.testing.assert_array_equal(poses[5, 9:], expected)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_base_task_fused_reference_equals_the_generic_one(robot, seed):
    _update(robot, seed)
    task = BaseTask(robot, "trunk", weight=[1, 2, 3, 4, 5, 6], kp=[1, 2, 3, 4, 5, 6], kd=7.0)
    task.set_target(
        pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.2, -0.1, 0.5])),
        np.array([0.3, 0.1, 0.0, 0.0, 0.0, 0.4]),
    )
    task.target_acceleration = np.arange(6.0)
    J, ref = task.acceleration_reference(robot)
    J_ref, ref_ref = Task.acceleration_reference(task, robot)
    np.testing.assert_allclose(J, J_ref, atol=1e-12)
    np.testing.assert_allclose(ref, ref_ref, atol=1e-10)


@pytest.mark.parametrize("seed", [0, 1])
def test_base_bounds_height_rows_are_the_frames_jacobian_rows(robot, seed):
    _update(robot, seed)
    bounds = BaseBounds(robot, "trunk", height_frames={f: (0.05, 2.0) for f in KNEES})
    C, lo, hi = bounds.rows(robot)
    for i, name in enumerate(KNEES, start=2):
        fid = robot.frame_id(name)
        np.testing.assert_allclose(C[i], robot.frame_jacobian(fid)[2], atol=1e-12)
        value = robot.frame_placement(fid).translation[2]
        vel = robot.frame_jacobian(fid)[2] @ robot.v
        h = bounds.horizon
        expected = 2.0 * (0.05 - value - vel * h) / h**2 - robot.frame_drift(fid)[2]
        assert lo[i] == pytest.approx(expected, abs=1e-9)
    assert np.all(lo <= hi)


def test_base_bounds_set_crossed_keep_an_interval_not_an_equality(robot):
    _update(robot, 3)
    bounds = BaseBounds(robot, "trunk")
    bounds.height = (0.6, 0.3)  # crossed after construction
    _, lo, hi = bounds.rows(robot)
    assert lo[0] < hi[0]  # the mended row keeps both ends (it once became lo = hi)
    bounds.height = (0.3, 0.6)
    _, lo2, hi2 = bounds.rows(robot)
    assert (lo[0], hi[0]) == pytest.approx((lo2[0], hi2[0]))


def test_support_polygon_uses_the_updates_com(robot):
    q = b1z1.stand_configuration(robot.model)
    robot.update(q, np.zeros(robot.nv))
    poly = SupportPolygon(robot, margin=0.0)
    poly.set_stance(robot, ["FL_foot", "FR_foot", "RL_foot", "RR_foot"])
    C, lo, hi = poly.rows(robot)
    assert C.shape == (4, robot.nv) and np.all(np.isneginf(lo))
    # standing still over the feet: zero acceleration satisfies every edge row
    assert np.all(hi > 0)
    # each row is a unit edge normal times the CoM Jacobian's horizontal rows
    d = robot.model.createData()
    Jcom = pin.jacobianCenterOfMass(robot.model, d, q, False)[:2]
    normals, *_ = np.linalg.lstsq(Jcom.T, C.T, rcond=None)
    np.testing.assert_allclose(normals.T @ Jcom, C, atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=0), 1.0, atol=1e-10)


def test_support_polygon_stance_follows_each_new_stance(robot):
    """set_stance: the same tuple again changes nothing; a list edited in place, another
    tuple or assigned feet are taken as given."""
    poly = SupportPolygon(robot)
    fid = robot.frame_id
    three = ("FL_foot", "FR_foot", "RR_foot")
    poly.set_stance(robot, three)
    assert poly.feet == [fid(f) for f in three]
    poly.set_stance(robot, three)
    assert poly.feet == [fid(f) for f in three]
    frames = ["FL_foot", "FR_foot", "RL_foot"]
    poly.set_stance(robot, frames)
    assert poly.feet == [fid(f) for f in frames]
    frames[2] = "RR_foot"  # the same list, edited
    poly.set_stance(robot, frames)
    assert poly.feet == [fid(f) for f in frames]
    poly.feet = [fid("FL_foot")]  # assigned: the next set_stance resolves again
    poly.set_stance(robot, three)
    assert poly.feet == [fid(f) for f in three] and poly.num_rows(robot) == 3


def _random_qp(seed: int, n: int = 12, n_eq: int = 3, n_in: int = 8) -> QPProblem:
    rng = np.random.default_rng(seed)
    L = rng.normal(size=(n, n))
    H = L @ L.T + 0.1 * np.eye(n)
    x0 = rng.normal(size=n)
    A = rng.normal(size=(n_eq, n))
    C = rng.normal(size=(n_in, n))
    cx = C @ x0
    lo = cx - rng.uniform(0.0, 1.0, n_in)
    hi = cx + rng.uniform(0.0, 1.0, n_in)
    lo[0] = -np.inf
    return QPProblem(H, rng.normal(size=n) * 5, A, A @ x0, C, lo, hi, x0 - 1.0, np.full(n, np.inf))


@pytest.mark.parametrize("seed", range(5))
def test_daqp_solver_matches_qpsolvers_and_is_history_free(seed):
    p = _random_qp(seed)
    ref = QpsolversSolver("quadprog").solve(p)
    a, b = DaqpSolver(), DaqpSolver()
    for other in range(3):  # a history of other problems changes nothing
        a.solve(_random_qp(100 + other))
    sa, sb = a.solve(p), b.solve(p)
    assert ref.ok and sa.ok and sb.ok and sa.status == "SOLVED"
    np.testing.assert_allclose(sa.x, ref.x, atol=1e-6)
    np.testing.assert_array_equal(sa.x, sb.x)
    assert sa.violation <= 1e-6


def test_daqp_solver_keeps_daqps_own_report_of_the_last_solve():
    solver = DaqpSolver()
    assert solver.last_info == {}
    sol = solver.solve(_random_qp(1))
    assert sol.ok and solver.last_info["iterations"] == sol.iterations
    with _compiled.reference_path():  # through DAQP's Python wrapper: its timings too
        sol = solver.solve(_random_qp(1))
    info = solver.last_info
    assert sol.ok and info["iterations"] == sol.iterations
    assert info["setup_time"] >= 0.0 and info["solve_time"] >= 0.0


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")
def test_daqp_direct_call_gives_the_python_wrappers_answers():
    """The C call from a kernel and daqp.solve on the same problem: the same x to the bit.

    With the equality rows eliminated first (the default) DAQP solves a smaller problem:
    the same verdicts, the same answer to round-off, the equalities held.
    """
    from wbc_qp.solvers import daqp_solver

    if not daqp_solver._quadprog_address():
        pytest.skip("the direct call is off for this DAQP release (daqp.solve serves)")
    assert daqp_solver._direct_ok()
    full, reduced = DaqpSolver(eliminate_equalities=False), DaqpSolver()
    assert reduced.eliminate_equalities and not full.eliminate_equalities
    for seed in range(20):
        p = _random_qp(seed, n_eq=1 + seed % 4)
        if seed % 5 == 4:
            p.l[1], p.u[1] = 1.0, 0.0  # infeasible
        direct, small = full.solve(p), reduced.solve(p)
        with _compiled.reference_path():
            wrapped = full.solve(p)
        assert (direct.ok, direct.status, direct.iterations) == (
            wrapped.ok,
            wrapped.status,
            wrapped.iterations,
        )
        assert (small.ok, small.status) == (wrapped.ok, wrapped.status)
        if direct.ok:
            np.testing.assert_array_equal(direct.x, wrapped.x)
            np.testing.assert_allclose(small.x, wrapped.x, atol=1e-8)
            np.testing.assert_allclose(p.A @ small.x, p.b, atol=1e-10)
            assert small.violation <= 1e-9
        assert seed % 5 != 4 or not (direct.ok or small.ok)


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")
def test_equality_elimination_falls_back_on_a_rank_deficient_a():
    """Equality rows that repeat one another: nothing eliminated, DAQP's own answer."""
    p = _random_qp(2, n_eq=3)
    p.A[2] = 2.0 * p.A[0]  # a repeated row (consistent: b follows)
    p.b[2] = 2.0 * p.b[0]
    f, i = _kernels.eq_workspace_sizes(p.n, 3, p.C.shape[0])
    E, Ei = np.zeros(f), np.zeros(i, dtype=np.int32)
    assert _kernels.eq_reduce(p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub, 1e30, E, Ei) == -1
    with _compiled.reference_path():
        ref = DaqpSolver().solve(p)
    sol = DaqpSolver().solve(p)
    assert sol.ok == ref.ok
    if ref.ok:
        np.testing.assert_array_equal(sol.x, ref.x)


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")
def test_equality_elimination_keeps_the_qps_answer_on_walking_like_structure():
    """A floating-base-like equality block (dense dynamics rows, sparse contact rows),
    bounded variables among the eliminated ones: the reduced and the full answers agree."""
    rng = np.random.default_rng(7)
    n, nc = 31, 6
    A = np.zeros((12, n))
    A[:6] = rng.normal(size=(6, n)) * np.r_[np.full(25, 40.0), np.ones(6)]  # masses, forces
    for i in range(6):
        A[6 + i, :6] = rng.normal(size=6)
        A[6 + i, 6 + 3 * (i // 3) : 9 + 3 * (i // 3)] = rng.normal(size=3)
    L = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.2)
    H = L @ L.T + 0.01 * np.eye(n)
    x0 = rng.normal(size=n)
    C = rng.normal(size=(nc, n)) * (rng.random((nc, n)) < 0.4)
    lo, hi = C @ x0 - rng.uniform(0, 0.2, nc), C @ x0 + rng.uniform(0, 0.2, nc)
    lb, ub = x0 - rng.uniform(0, 0.3, n), x0 + rng.uniform(0, 0.3, n)
    lb[25:], ub[25:] = -np.inf, np.inf
    p = QPProblem(H, rng.normal(size=n) * 10, A, A @ x0, C, lo, hi, lb, ub)
    full, small = DaqpSolver(eliminate_equalities=False).solve(p), DaqpSolver().solve(p)
    assert full.ok and small.ok
    np.testing.assert_allclose(small.x, full.x, atol=1e-7)
    obj = [0.5 * x @ H @ x + p.g @ x for x in (full.x, small.x)]
    assert obj[1] == pytest.approx(obj[0], rel=1e-9, abs=1e-9)


def test_daqp_solver_reports_an_infeasible_qp_without_an_answer():
    p = _random_qp(0)
    p.l[1], p.u[1] = 1.0, 0.0  # crossed row: no x satisfies it
    sol = DaqpSolver().solve(p)
    assert not sol.ok and sol.x is None and sol.status != "SOLVED"


def test_daqp_solver_rejects_bad_settings():
    with pytest.raises(ValueError, match="primal_tol"):
        DaqpSolver(primal_tol=0.0)
    with pytest.raises(ValueError, match="iter_limit"):
        DaqpSolver(iter_limit=0)


def test_swing_evaluation_in_floats_matches_numpy_polynomials():
    swing = SwingTrajectory(np.array([0.0, 0.1, 0.04]), np.array([0.2, 0.0, 0.1]), 0.2, 0.08)
    swing.retarget(np.array([0.25, 0.05, 0.1]), 0.3)
    c = _quintic.quintic(
        (np.array([0.0, 1.0]), np.array([0.5, -1.0]), np.array([2.0, 0.0])),
        (np.array([1.0, 0.0]), np.zeros(2), np.zeros(2)),
        0.3,
    )
    for tau in (0.0, 0.07, 0.3):
        p, v, a = _quintic.evaluate(c, tau)
        for k in range(2):
            poly = np.polynomial.Polynomial(c[:, k])
            assert p[k] == pytest.approx(poly(tau), abs=1e-12)
            assert v[k] == pytest.approx(poly.deriv(1)(tau), abs=1e-10)
            assert a[k] == pytest.approx(poly.deriv(2)(tau), abs=1e-9)
    end = swing.evaluate(1.0)
    np.testing.assert_allclose(end.position, [0.25, 0.05, 0.1], atol=1e-12)
    np.testing.assert_allclose(end.velocity, 0.0, atol=1e-9)


def test_without_a_view_of_pinocchios_poses_a_copy_gives_the_same_rows(monkeypatch):
    import wbc_qp.model as model_module

    view = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    monkeypatch.setattr(model_module, "_pose_view", lambda data: None)
    copied = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    rows = []
    for robot in (view, copied):
        _update(robot, 4)
        tasks = [
            FrameTask(robot, "gripperStator", [1, 2, 3], [4, 5, 6], kp=[1, 2, 3, 4, 5, 6], kd=2.0),
            BaseTask(robot, "trunk", weight=1.0, kp=3.0, kd=4.0),
        ]
        rot, rot_b = pin.exp3(np.array([0.2, 0.1, -0.3])), pin.exp3(np.array([0.0, 0.1, 0.4]))
        tasks[0].set_target(pin.SE3(rot, np.array([0.5, 0.1, 0.6])))
        tasks[1].set_target(pin.SE3(rot_b, np.array([0.1, 0.0, 0.5])))
        J, ref = np.zeros((12, robot.nv)), np.zeros(12)
        tasks[0].fill_acceleration_reference(robot, J, ref, 0)
        tasks[1].fill_acceleration_reference(robot, J, ref, 6)
        rows.append((J, ref, robot.frame_poses().copy()))
    assert copied.frame_poses() is not view.frame_poses()
    for a, b in zip(rows[0], rows[1], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")
def test_daqp_packed_direct_call_follows_the_problems_arrays():
    """The table of a problem's array addresses is remade when the arrays are new ones.

    The same problem object again and again (a formulation's buffers), then copies (new
    arrays every solve: after a few, passed one by one), then the buffers changed in
    place: every answer is the one a fresh solver gives on a copy, to the bit (and,
    without the equality elimination, the wrapper's).
    """

    def fresh(p: QPProblem, eliminate: bool) -> np.ndarray:
        copy = QPProblem(*(np.array(a) for a in (p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub)))
        return DaqpSolver(eliminate_equalities=eliminate).solve(copy).x

    for eliminate in (False, True):
        solver = DaqpSolver(eliminate_equalities=eliminate)
        p = _random_qp(3)
        ref = fresh(p, eliminate)
        if not eliminate:
            with _compiled.reference_path():
                np.testing.assert_array_equal(solver.solve(p).x, ref)
        for k in range(12):
            q = p if k < 4 or k >= 8 else QPProblem(*(np.array(a) for a in (
                p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub)))  # fmt: skip
            np.testing.assert_array_equal(solver.solve(q).x, ref)
        p.g[:] += 1.0  # in place: the packed table reads the new numbers
        before, ref = ref, fresh(p, eliminate)
        assert np.abs(ref - before).max() > 1e-3
        np.testing.assert_array_equal(solver.solve(p).x, ref)
