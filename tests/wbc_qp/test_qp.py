import numpy as np
import pinocchio as pin
import pytest

from robots import b1z1
from wbc_qp.constraints import JointLimits, PointContact
from wbc_qp.formulations import DifferentialIKQP, InverseDynamicsQP
from wbc_qp.model import RobotModel
from wbc_qp.solvers import ProxQPSolver, QpsolversSolver
from wbc_qp.tasks import BaseTask, ContactForceTask, FrameTask, PostureTask


@pytest.fixture(scope="module")
def robot():
    return RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)


def _setup(robot, seed, fmax=700.0, active=b1z1.FOOT_FRAMES):
    rng = np.random.default_rng(seed)
    q = b1z1.stand_configuration(robot.model)
    q[7:] += rng.normal(scale=0.05, size=robot.nq - 7)
    v = rng.normal(scale=0.2, size=robot.nv)
    robot.update(q, v)
    base = BaseTask(robot, "trunk", [10, 10, 20, 20, 20, 10], kp=100, kd=20)
    base.set_target(pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5])))
    ee = FrameTask(robot, "gripperStator", 30.0, 3.0, kp=200, kd=28)
    ee.set_target(pin.SE3(np.eye(3), np.array([0.7, 0.1, 0.5])))
    posture = PostureTask(robot, 0.1)
    posture.set_target(b1z1.stand_configuration(robot.model))
    contacts = [PointContact(robot, f, mu=0.6, fmax=fmax) for f in b1z1.FOOT_FRAMES]
    form = InverseDynamicsQP(
        robot, [base, ee, posture], contacts, ContactForceTask(1e-4, 60.9), JointLimits(robot)
    )
    return form, form.build(list(active))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("active", [b1z1.FOOT_FRAMES, ("FL_foot", "RR_foot")])
def test_id_solution_satisfies_dynamics_friction_and_limits(robot, seed, active):
    form, problem = _setup(robot, seed, active=active)
    sol = ProxQPSolver().solve(problem)
    assert sol.ok, sol.status
    res = form.recover(sol.x)
    # full equations of motion: M a + h = S^T tau + sum J_c^T f
    rhs = np.zeros(robot.nv)
    rhs[robot.actuated_v] = res.tau
    for name, f in res.forces.items():
        J = robot.frame_jacobian(robot.frame_id(name))[:3]
        rhs += J.T @ f
    np.testing.assert_allclose(robot.M @ res.a + robot.nle, rhs, atol=1e-4)
    for f in res.forces.values():
        assert f[2] >= -1e-6
        assert abs(f[0]) <= 0.6 * f[2] + 1e-6 and abs(f[1]) <= 0.6 * f[2] + 1e-6
        assert f[2] <= 700 + 1e-6
    assert np.all(np.abs(res.tau) <= robot.tau_max[robot.actuated_v] + 1e-6)
    assert set(res.forces) == set(active)
    # stance feet do not accelerate
    for name in active:
        c = form.contacts[name]
        J, rhs_c = c.acceleration_rows(robot)
        np.testing.assert_allclose(J @ res.a, rhs_c, atol=1e-5)


@pytest.mark.parametrize("seed", range(5))
def test_proxqp_agrees_with_exact_backends(robot, seed):
    form, problem = _setup(robot, seed)
    x = ProxQPSolver(eps_abs=1e-9).solve(problem).x
    tau = form.recover(x).tau
    for backend in ("daqp", "quadprog"):
        exact = QpsolversSolver(backend).solve(problem)
        assert exact.ok
        np.testing.assert_allclose(form.recover(exact.x).tau, tau, atol=1e-3)


def test_warm_started_solver_keeps_one_problem_per_contact_mode(robot):
    solver = ProxQPSolver()
    for seed in range(3):
        for active in (b1z1.FOOT_FRAMES, ("FL_foot", "RR_foot"), ("FR_foot", "RL_foot")):
            _, p = _setup(robot, seed, active=active)
            assert solver.solve(p).ok
    assert len(solver._qps) == 3


def test_infeasible_problem_reports_failure_without_nan(robot):
    # normal forces capped at 10 N cannot hold a 61 kg robot with bounded base accel
    form, problem = _setup(robot, 0, fmax=10.0)
    problem.lb[:6] = -0.1  # the base may not fall freely either
    problem.ub[:6] = 0.1
    sol = ProxQPSolver().solve(problem)
    assert not sol.ok and sol.x is None
    assert sol.cold_retry
    assert "SOLVED" not in sol.status or sol.violation > 1e-4


def test_differential_ik_holds_feet_and_agrees_with_daqp(robot):
    q = b1z1.stand_configuration(robot.model)
    robot.update(q, np.zeros(robot.nv))
    ee = FrameTask(robot, "gripperStator", 1.0, 0.1, ik_gain=5.0)
    ee.set_target(pin.SE3(np.eye(3), np.array([0.8, 0.0, 0.2])))
    base = BaseTask(robot, "trunk", [1, 1, 0.05, 0.5, 0.05, 1])
    base.set_target(robot.frame_placement(base.frame_id))
    posture = PostureTask(robot, 1e-3)
    posture.set_target(q)
    contacts = [PointContact(robot, f) for f in b1z1.FOOT_FRAMES]
    ik = DifferentialIKQP(robot, [ee, base, posture], contacts, dt=0.01)
    p = ik.build()
    sol = ProxQPSolver(eps_abs=1e-9).solve(p)
    assert sol.ok
    for f in b1z1.FOOT_FRAMES:
        J = robot.frame_jacobian(robot.frame_id(f))[:3]
        np.testing.assert_allclose(J @ sol.x, 0.0, atol=1e-6)
    exact = QpsolversSolver("daqp").solve(p)
    np.testing.assert_allclose(exact.x, sol.x, atol=1e-5)
    # the step moves the gripper toward the target
    before = robot.frame_placement(ee.frame_id).translation.copy()
    robot.update(pin.integrate(robot.model, q, sol.x * 0.01), np.zeros(robot.nv))
    after = robot.frame_placement(ee.frame_id).translation
    target = ee.target.translation
    assert np.linalg.norm(after - target) < np.linalg.norm(before - target)


class _HeightBand:
    """Bounds the base's z velocity to [lo, hi] (one inequality row)."""

    def __init__(self, nv, lo, hi):
        self.C = np.zeros((1, nv))
        self.C[0, 2] = 1.0
        self.lo, self.hi = np.array([lo]), np.array([hi])

    def rows(self, robot):
        return self.C, self.lo, self.hi


def test_differential_ik_inequalities_bound_the_answer_and_buffers_are_reused(robot):
    from wbc_qp.exceptions import ConfigurationError
    from wbc_qp.solvers import DaqpSolver

    q = b1z1.stand_configuration(robot.model)
    robot.update(q, np.zeros(robot.nv))
    ee = FrameTask(robot, "gripperStator", 1.0, 0.1, ik_gain=5.0)
    ee.set_target(pin.SE3(np.eye(3), np.array([0.9, 0.0, 0.0])))  # low: the base squats
    posture = PostureTask(robot, 1e-3)
    posture.set_target(q)
    contacts = [PointContact(robot, f) for f in b1z1.FOOT_FRAMES]
    with pytest.raises(ConfigurationError, match="inequalities"):
        DifferentialIKQP(robot, [ee, posture], contacts, inequalities=[object()])
    free = DaqpSolver().solve(DifferentialIKQP(robot, [ee, posture], contacts).build())
    assert free.ok and free.x[2] < -0.05  # unbounded, the base drops
    band = _HeightBand(robot.nv, -0.05, 0.05)
    ik = DifferentialIKQP(robot, [ee, posture], contacts, inequalities=[band])
    p = ik.build(copy=False)
    assert p.C.shape == (1, robot.nv) and p.l[0] == -0.05 and p.u[0] == 0.05
    sol = DaqpSolver().solve(p)
    assert sol.ok and sol.x[2] == pytest.approx(-0.05, abs=1e-8)
    assert p.violation(sol.x) < 1e-9
    # in place: the same structure refills the same buffers; copy=True owns its arrays
    assert ik.build(copy=False).H is p.H
    owned = ik.build()
    assert owned.H is not p.H and np.array_equal(owned.H, p.H)
