"""The compiled kernels agree with the numpy reference path they replace."""

import dataclasses
from contextlib import nullcontext as _nullcontext

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp import _compiled, _kernels
from wbc_qp.constraints.support_polygon import SupportPolygon, _hull_2d
from wbc_qp.controllers._legged_lane import LeggedLane
from wbc_qp.formulations.qp_problem import QPProblem

pytestmark = pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")


def _scene():
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return model, data


def _copy(p: QPProblem) -> list:
    return [np.array(getattr(p, f.name)) for f in dataclasses.fields(p) if f.name != "key"]


def _recording(ctl, store: dict, tag: str, monkeypatch=None) -> None:
    """Record every QP ``ctl`` builds, by ``build`` or inside one of its lanes' kernels."""
    build = ctl.qp.build

    def record(*args, _build=build, **kwargs):
        p = _build(*args, **kwargs)
        store.setdefault(tag, []).append(_copy(p))
        return p

    ctl.qp.build = record
    if monkeypatch is not None:
        run = LeggedLane.run

        def lane_run(self, c, _run=run):
            out = _run(self, c)
            if out is not None and c is ctl:  # (None: the controller builds the QP itself)
                store.setdefault(tag, []).append(_copy(self.problem))
            return out

        monkeypatch.setattr(LeggedLane, "run", lane_run)
        run_walking = LeggedLane.run_walking

        def lane_run_walking(self, c, *args, _run=run_walking):
            flags, out = _run(self, c, *args)
            if out is not None and c is ctl:  # (None: the tick goes on without the lane)
                store.setdefault(tag, []).append(_copy(self.problem))
            return flags, out

        monkeypatch.setattr(LeggedLane, "run_walking", lane_run_walking)


def _walk(wbc, t):
    moving = t > 0.5
    wbc.controller.set_command(v_x=0.4 if moving else 0.0, yaw_rate=0.5 if moving else 0.0)


def _reach(wbc, t):
    if t == 0.0:
        wbc.controller.set_command(ee_target=pin.SE3(np.eye(3), np.array([0.6, 0.0, 0.7])))


def _walk_then_stop(wbc, t):
    moving = 0.3 < t < 1.0
    wbc.controller.set_command(v_x=-0.3 if moving else 0.0, yaw_rate=-0.6 if moving else 0.0)
    if t == 0.0:
        wbc.controller.set_command(ee_target=pin.SE3(np.eye(3), np.array([0.7, 0.1, 0.5])))


@pytest.mark.parametrize(
    ("command", "ticks"), [(_walk, 900), (_reach, 300), (_walk_then_stop, 1400)]
)
def test_controller_agrees_with_the_reference_path_in_closed_loop(command, ticks, monkeypatch):
    """Two controllers on the same states, one compiled, one on the reference path.

    Walking covers standing (4 contacts, the support polygon), the switch to a trot and
    the trot (2 contacts, swing feet); reaching the standing QP with an EE target; walking
    backward while turning and reaching, then stopping, the switch back to standing (the
    base anchored over the feet, the command frame moved to it).
    """
    model, data = _scene()
    fast, ref = B1Z1WholeBodyController(model), B1Z1WholeBodyController(model)
    problems: dict = {}
    _recording(fast.controller, problems, "fast", monkeypatch)
    _recording(ref.controller, problems, "ref")
    stances = set()
    worst_qp = worst_tau = 0.0
    for i in range(ticks):
        t = i * model.opt.timestep
        command(fast, t)
        command(ref, t)
        with _compiled.reference_path():
            out_ref = ref.step(data)
        out = fast.step(data)  # writes the torques MuJoCo steps with
        assert out.status == out_ref.status == "ok"
        stances.add(len(out.stance))
        worst_tau = max(worst_tau, float(np.abs(out.tau - out_ref.tau).max()))
        np.testing.assert_allclose(
            out.ee_target.homogeneous, out_ref.ee_target.homogeneous, atol=1e-9
        )
        assert out.projected == out_ref.projected
        for x, y in zip(problems["fast"][-1], problems["ref"][-1], strict=True):
            finite = np.isfinite(y)
            np.testing.assert_array_equal(np.isfinite(x), finite)
            if finite.any():
                worst_qp = max(worst_qp, float(np.abs(x[finite] - y[finite]).max()))
        mujoco.mj_step(model, data)
    assert len(problems["fast"]) == len(problems["ref"]) >= ticks
    assert worst_qp < 1e-6 and worst_tau < 1e-6, (worst_qp, worst_tau)
    if command is not _reach:
        assert {2, 4} <= stances
    if command is _walk_then_stop:  # it stood again
        assert fast.controller.gait_switch.standing and ref.controller.gait_switch.standing


def test_log3_and_exp3_match_pinocchio():
    rng = np.random.default_rng(0)
    out = np.empty(3)
    R_out = np.empty((3, 3))
    axes = rng.normal(size=(60, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [rng.uniform(0, np.pi, 30), [0.0, 1e-9, 1e-5, 1e-3, np.pi - 1e-2, np.pi - 1e-4], [np.pi]]
    )
    for axis, angle in zip(axes, np.resize(angles, len(axes)), strict=True):
        w = axis * angle
        R = pin.exp3(w)
        _kernels.exp3(w, R_out)
        np.testing.assert_allclose(R_out, R, atol=1e-12)
        _kernels.log3(R, out, 0)
        np.testing.assert_allclose(pin.exp3(out), R, atol=1e-9)  # same rotation
        if angle < np.pi - 1e-6:  # away from pi the vector is unique
            np.testing.assert_allclose(out, pin.log3(R), atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_support_rows_match_the_reference_hull_and_rows(seed):
    rng = np.random.default_rng(seed)
    k = 3 + seed % 2
    pts = rng.uniform(-0.4, 0.4, size=(k, 2))
    if seed == 5:  # collinear feet: a degenerate two-point hull
        pts[:, 1] = 0.5 * pts[:, 0]
    com, com_v, drift = rng.normal(size=3) * 0.1, rng.normal(size=3), rng.normal(size=3)
    Jcom = rng.normal(size=(3, 7))
    C = np.zeros((k + 2, 7))
    lo, hi = np.zeros(k + 2), np.zeros(k + 2)
    _kernels.support_rows(pts, com, com_v, drift, Jcom, 0.05, 0.2, C, lo, hi, 1)
    hull = _hull_2d(pts)
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    b = np.einsum("ij,ij->i", normals, hull) - 0.05
    h = 0.2
    want = 2.0 * (b - normals @ (com[:2] + com_v[:2] * h)) / h**2 - normals @ drift[:2]
    want = np.maximum(want, -normals @ drift[:2] - 2.0 * (normals @ com_v[:2]) / h)
    m = len(hull)
    np.testing.assert_allclose(C[1 : 1 + m], normals @ Jcom[:2], atol=1e-12)
    np.testing.assert_allclose(hi[1 : 1 + m], want, atol=1e-9)
    assert np.all(np.isneginf(lo[1 : 1 + k])) and np.all(np.isposinf(hi[1 + m : 1 + k]))
    assert not C[1 + m : 1 + k].any()


def test_violation_kernel_matches_the_reference():
    rng = np.random.default_rng(3)
    n = 9
    p = QPProblem(
        np.eye(n),
        np.zeros(n),
        rng.normal(size=(3, n)),
        rng.normal(size=3),
        rng.normal(size=(5, n)),
        np.r_[-np.inf, rng.normal(size=4) - 1],
        np.r_[rng.normal(size=4) + 1, np.inf],
        np.full(n, -0.5),
        np.r_[np.full(n - 1, 0.5), np.inf],
    )
    for _ in range(20):
        x = rng.normal(size=n)
        fast = p.violation(x)
        with _compiled.reference_path():
            ref = p.violation(x)
        assert fast == pytest.approx(ref, abs=1e-12) and ref > 0
    x[4] = np.nan  # a non-finite answer is never feasible, on either path
    assert p.violation(x) == np.inf
    with _compiled.reference_path():
        assert p.violation(x) == np.inf


@pytest.mark.parametrize("seed", range(3))
def test_point_drifts_from_the_jacobian_rates_match_pinocchio(seed):
    from wbc_qp.model import RobotModel

    robot = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    rng = np.random.default_rng(seed)
    q = pin.integrate(
        robot.model, b1z1.stand_configuration(robot.model), rng.normal(size=robot.nv) * 0.3
    )
    robot.update(q, rng.normal(size=robot.nv))
    names = ("FL_calf", "RR_thigh", "FR_foot", "gripperStator", "trunk")
    fids = [robot.frame_id(f) for f in names]
    ref = np.array([robot.frame_drift(f)[2] for f in fids])  # Pinocchio's, per frame
    P = np.array([robot.frame_placement(f).translation for f in fids])
    masks = np.array([robot.support_mask(f) for f in fids])
    dJ = robot.joint_jacobian_rates()
    assert np.shares_memory(robot.joint_jacobian_rates(), dJ)  # Pinocchio's buffer
    out = np.empty(len(fids))
    _kernels.point_drift_z(dJ, robot.data.J, masks, P, robot.v, out)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    assert np.abs(ref).max() > 0.1  # the state moves: the drifts are not trivially zero
    # the extra pass leaves the update's accelerations (the drifts' source) as they were
    np.testing.assert_array_equal(
        pin.getFrameClassicalAcceleration(
            robot.model, robot.data, fids[0], pin.LOCAL_WORLD_ALIGNED
        ).vector[2],
        ref[0],
    )


def test_state_check_fast_path_rejects_what_the_reference_rejects():
    from wbc_qp.exceptions import ConfigurationError
    from wbc_qp.model import RobotModel

    robot = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    q, v = b1z1.stand_configuration(robot.model), np.zeros(robot.nv)
    for flag in (True, False):
        with _compiled.reference_path() if not flag else _nullcontext():
            assert robot.check_state(q, v)[0] is q
            bad_v = v.copy()
            bad_v[3] = np.inf
            with pytest.raises(ConfigurationError, match="finite"):
                robot.check_state(q, bad_v)
            with pytest.raises(ConfigurationError, match="q must have shape"):
                robot.check_state(q[:-1], v)
            q32, v_list = q.astype(np.float32), v.tolist()
            assert robot.check_state(q32, v_list)[0].dtype == np.float64


def test_the_switch_selects_the_path(monkeypatch):
    model, data = _scene()
    wbc = B1Z1WholeBodyController(model)

    def boom(*args):
        raise RuntimeError("kernel called")

    # the objective's kernel (the first compiled tick), and the fused build (later ones)
    monkeypatch.setattr(_kernels, "objective", boom)
    monkeypatch.setattr(_kernels, "id_assemble", boom)
    monkeypatch.setattr(_kernels, "id_assemble_packed", boom)
    with _compiled.reference_path():
        assert not _compiled.ENABLED
        assert wbc.step(data).status == "ok"
    assert _compiled.ENABLED
    with pytest.raises(RuntimeError, match="kernel called"):
        wbc.step(data)


def test_support_polygon_fill_rows_needs_three_feet():
    robot = B1Z1WholeBodyController(_scene()[0]).robot
    sp = SupportPolygon(robot)
    sp.set_stance(robot, ["FL_foot", "RR_foot"])
    assert sp.num_rows(robot) == 0
    sp.set_stance(robot, ["FL_foot", "FR_foot", "RR_foot"])
    assert sp.num_rows(robot) == 3


def _ik_problem(robot, q):
    from wbc_qp.constraints.point_contact import PointContact
    from wbc_qp.formulations import DifferentialIKQP
    from wbc_qp.tasks import BaseTask, FrameTask, PostureTask

    ee = FrameTask(robot, "gripperStator", 1.0, 0.1, ik_gain=5.0)
    ee.set_target(pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.3, 0.4), np.array([0.8, 0.1, 0.3])))
    ee.target_velocity = np.array([0.1, -0.2, 0.05, 0.0, 0.3, -0.1])
    base = BaseTask(robot, "trunk", [1, 1, 0.05, 0.5, 0.05, 1])
    base.set_target(pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.3), np.array([0.1, 0.0, 0.5])))
    base.target_velocity = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.2])
    posture = PostureTask(robot, 1e-3)
    posture.set_target(q)
    contacts = [PointContact(robot, f) for f in b1z1.FOOT_FRAMES[:2]]
    return DifferentialIKQP(robot, [ee, base, posture], contacts, dt=0.01)


@pytest.mark.parametrize("seed", range(3))
def test_differential_ik_build_matches_the_reference_path(seed):
    """Velocity references, objective and joint-limit box: compiled equals numpy."""
    from wbc_qp.model import RobotModel

    robot = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    rng = np.random.default_rng(seed)
    q0 = b1z1.stand_configuration(robot.model)
    q = pin.integrate(robot.model, q0, rng.normal(size=robot.nv) * 0.4)  # some past limits
    robot.update_kinematics(q)
    ik = _ik_problem(robot, q0)
    fast = ik.build()
    with _compiled.reference_path():
        ref = ik.build()
    for f in dataclasses.fields(fast):
        if f.name != "key":
            np.testing.assert_allclose(
                getattr(fast, f.name), getattr(ref, f.name), rtol=1e-12, atol=1e-12
            )
    assert np.abs(fast.g).max() > 1e-3 and np.any(fast.lb > -fast.ub)  # a real problem


def test_update_kinematics_gives_update_jacobians_and_refuses_drifts():
    from wbc_qp.exceptions import ConfigurationError
    from wbc_qp.model import RobotModel

    full = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    kin = RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)
    rng = np.random.default_rng(4)
    q = pin.integrate(
        full.model, b1z1.stand_configuration(full.model), rng.normal(size=full.nv) * 0.3
    )
    full.update(q, rng.normal(size=full.nv))
    kin.update_kinematics(q)
    assert not kin.v.any()
    for name in ("FL_foot", "gripperStator", "trunk"):
        fid = full.frame_id(name)
        np.testing.assert_allclose(kin.frame_jacobian(fid), full.frame_jacobian(fid), atol=1e-12)
        np.testing.assert_allclose(
            kin.frame_placement(fid).homogeneous, full.frame_placement(fid).homogeneous, atol=1e-12
        )
        with pytest.raises(ConfigurationError, match="frame_drift needs update"):
            kin.frame_drift(fid)
    with pytest.raises(ConfigurationError, match="com_drift needs update"):
        kin.com_drift()
    kin.update(q, full.v)  # a full update makes the drifts available again
    fid = full.frame_id("FL_foot")
    np.testing.assert_allclose(kin.frame_drift(fid), full.frame_drift(fid), atol=1e-12)
    with pytest.raises(ConfigurationError, match="finite"):
        kin.update_kinematics(np.full(kin.nq, np.nan))


def test_recorded_walking_qps_have_one_answer_whatever_the_solver_history(monkeypatch):
    """The ID QP is strictly convex: its answer does not depend on who solved what before.

    Two ProxQP instances, one warm-started through every tick and one through every
    third (another history, other warm starts and cold retries), and the history-free
    DAQP agree on each recorded QP of a stand-trot-stand walk.
    """
    from wbc_qp.solvers import DaqpSolver, ProxQPSolver

    model, data = _scene()
    wbc = B1Z1WholeBodyController(model)
    problems: dict = {}
    _recording(wbc.controller, problems, "walk", monkeypatch)
    for i in range(700):
        _walk(wbc, i * model.opt.timestep)
        wbc.step(data)
        mujoco.mj_step(model, data)
    names = [f.name for f in dataclasses.fields(QPProblem) if f.name != "key"]
    recorded = [QPProblem(**dict(zip(names, arrays, strict=True))) for arrays in problems["walk"]]
    # at eps_abs 1e-9 they differ by up to 8e-6 (tolerance over H's smallest eigenvalue, 1e-4)
    every, sparse = ProxQPSolver(eps_abs=1e-11), ProxQPSolver(eps_abs=1e-11)
    exact = DaqpSolver()
    worst = 0.0
    for i, p in enumerate(recorded):
        a = every.solve(p)
        if i % 3:
            continue
        b, c = sparse.solve(p), exact.solve(p)
        assert a.ok and b.ok and c.ok
        worst = max(worst, np.abs(a.x - b.x).max(), np.abs(a.x - c.x).max())
    assert worst < 1e-6
    assert {len(p.b) for p in recorded} >= {6 + 12, 6 + 6}  # four and two feet down
    assert len(recorded) >= 700


def test_swing_evaluation_kernel_matches_the_reference_through_retargets():
    from wbc_qp.locomotion import SwingTrajectory

    swing = SwingTrajectory(np.array([0.3, 0.1, 0.02]), np.array([0.45, 0.12, 0.02]), 0.2)
    targets = [np.array([0.47, 0.1, 0.02]), np.array([0.5, 0.15, 0.05]), np.array([0.5, 0.1, 0.0])]
    for k, phase in enumerate((0.2, 0.45, 0.7)):  # before and after the apex
        swing.retarget(targets[k], phase)
    for phase in np.linspace(-0.1, 1.1, 61):
        fast = swing.evaluate(phase)
        with _compiled.reference_path():
            ref = swing.evaluate(phase)
        for a, b in zip(fast, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("ki", [0.0, 5000.0])
def test_arm_controller_agrees_with_the_reference_path(ki):
    """ArmController's kernels (integral, torque finish, fused build) against numpy."""
    from robots import arms
    from wbc_qp.controllers import ArmController
    from wbc_qp.model import RobotModel

    q0 = arms.ready_configuration("z1")
    ctls = []
    for _ in range(2):
        robot = RobotModel(arms.load_pinocchio("z1"))
        ctl = ArmController(robot, arms.arm_info("z1").ee_frame, q0, ee_ki=ki)
        robot.update(q0, np.zeros(robot.nv))
        start = robot.frame_placement(ctl.ee.frame_id)
        rot = start.rotation @ pin.exp3(np.array([0.0, 0.1, 0.05]))
        ctl.set_target(pin.SE3(rot, start.translation + 0.02), np.full(6, 0.02))
        ctls.append(ctl)
    rng = np.random.default_rng(0)
    for _ in range(30):
        q = q0 + rng.normal(0.0, 0.02, q0.shape)
        v = rng.normal(0.0, 0.3, q0.shape)
        fast = ctls[0].compute(q, v)
        with _compiled.reference_path():
            ref = ctls[1].compute(q, v)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ctls[0].integral, ctls[1].integral, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ctls[0].last.tau, ctls[1].last.tau, rtol=0, atol=1e-6)
    assert ki == 0.0 or np.abs(ctls[0].integral).max() > 0


@pytest.mark.parametrize("seed", range(4))
def test_gait_schedule_compiled_matches_its_python_source(seed):
    """The scheduler's kernels and their Python source: the same answers, to the bit.

    Random commands, dt, ramps, direct gait requests and restores, over a trot and a
    four-beat walk.
    """
    from wbc_qp.locomotion import Gait, GaitSwitch

    legs = ("FL", "FR", "RL", "RR")
    rng = np.random.default_rng(seed)
    ramp = float(rng.choice([0.0, 0.05, 0.3]))
    walk = (
        Gait.trot((("FL", "RR"), ("FR", "RL")), period=0.5, duty=float(rng.choice([0.4, 0.6])))
        if seed % 2
        else Gait.walk(("RL", "FL", "RR", "FR"), period=0.8, duty=0.8)
    )
    switches = [GaitSwitch(Gait.stand(legs), walk, ramp_duration=ramp) for _ in range(2)]
    command = (0.3, 0.0)
    for tick in range(1500):
        if rng.random() < 0.01:
            command = (float(rng.choice([0.0, 0.01, 0.3])), float(rng.choice([0.0, 0.5])))
        request = rng.random() < 0.004
        restore = rng.random() < 0.004
        dt = float(rng.choice([0.002, 0.01]))
        answers = []
        for k, switch in enumerate(switches):
            with _compiled.reference_path() if k else _nullcontext():
                if request:
                    switch.scheduler.request_gait(switch.walk if tick % 2 else switch.stand)
                if restore:
                    switch.restore(switch.state())
                switch.update(*command, dt)
            g = switch.scheduler
            answers.append(
                (g.time, g.gait, g.pending, g.stance_legs(), switch.idle_time, switch.standing)
                + tuple(
                    (g.force_scale(leg), g.swing_phase(leg), g.time_to_liftoff(leg), g.phase)
                    for leg in legs
                )
            )
        assert answers[0] == answers[1], tick
    assert switches[0].state() == switches[1].state()


def test_switching_paths_mid_walk_keeps_walking():
    """A controller stepped on both paths in turn (every 0.3 s) walks on, upright.

    The swing curves live on one path at a time: at each switch the legs in swing start
    new curves from where their feet are.
    """
    model, data = _scene()
    wbc = B1Z1WholeBodyController(model)
    for i in range(1650):
        _walk(wbc, i * model.opt.timestep)
        with _compiled.reference_path() if (i // 150) % 2 else _nullcontext():
            out = wbc.step(data)
        assert out.status == "ok"
        mujoco.mj_step(model, data)
    assert data.qpos[2] > 0.4 and np.hypot(*data.qpos[:2]) > 0.5
    assert wbc.controller._path == "compiled"


def test_enabled_tasks_and_gathered_parameters_follow_changes_in_place_and_rebinds():
    """The packed weight mask and the parameter gather see every way a task can change.

    Checked against each task's own ``enabled`` and, for the gathered parameters, against
    the QP the reference path builds from the same state.
    """
    from wbc_qp.tasks import FramePositionTask

    model, data = _scene()
    fast, ref = B1Z1WholeBodyController(model), B1Z1WholeBodyController(model)
    for wbc in (fast, ref):
        wbc.step(data)
    qp = fast.controller.qp

    def expected():
        return tuple(t for t in qp.tasks if t.enabled)

    def same_qp(change):
        for wbc in (fast, ref):
            change(wbc.controller)
        problems = []
        for wbc, path in ((fast, _nullcontext()), (ref, _compiled.reference_path())):
            with path:
                problems.append(wbc.controller.qp.build(None, copy=True))
        for f in dataclasses.fields(problems[0]):
            x, y = getattr(problems[0], f.name), getattr(problems[1], f.name)
            if isinstance(x, np.ndarray):
                np.testing.assert_allclose(x, y, atol=1e-9, err_msg=f.name)
        assert qp._enabled_tasks() == expected()

    same_qp(lambda c: None)
    same_qp(lambda c: c.posture.weight.__setitem__(slice(None), 0.0))  # in place: off
    same_qp(lambda c: c.posture.set_weight(0.3))  # rebound: on again
    same_qp(lambda c: c.ee.target_velocity.__setitem__(0, 0.2))  # in place
    same_qp(lambda c: setattr(c.ee, "target_velocity", np.full(6, -0.1)))  # rebound
    same_qp(lambda c: setattr(c.ee, "target_acceleration", np.full(6, 0.5)))
    extra = FramePositionTask(fast.robot, fast.controller.cfg.ee_frame, 1.0)
    extra.set_target_from_robot(fast.robot)
    fast.controller.qp.tasks.append(extra)  # a task added to the list counts
    assert qp._enabled_tasks() == expected() and extra in qp._enabled_tasks()


def test_arm_set_target_in_place_gives_the_checked_paths_torques():
    """ArmController.set_target's compiled path writes the EE target in place.

    The EE task keeps its arrays (so the QP build's packed table holds); the torques are
    those of a controller whose targets go through the checked numpy path; bad input
    still raises, naming the argument.
    """
    from robots import arms
    from wbc_qp.controllers import ArmController
    from wbc_qp.exceptions import ConfigurationError
    from wbc_qp.model import RobotModel

    q0 = arms.ready_configuration("ur5")
    ctls = [
        ArmController(RobotModel(arms.load_pinocchio("ur5")), arms.arm_info("ur5").ee_frame, q0)
        for _ in range(2)
    ]
    for c in ctls:
        c.robot.update(q0, np.zeros(c.robot.nv))
    start = ctls[0].robot.frame_placement(ctls[0].ee.frame_id).copy()
    v = np.zeros(ctls[0].robot.nv)
    fast, slow = ctls
    velocity_array = fast.ee.target_velocity
    for i in range(40):
        p = start.translation + 0.03 * np.array([np.sin(0.1 * i), 0.0, np.cos(0.1 * i) - 1])
        pose, vel = pin.SE3(start.rotation, p), np.r_[0.01 * i, 0.0, 0.0, 0.0, 0.0, 0.0]
        fast.set_target(pose, vel)
        with _compiled.reference_path():
            slow.set_target(pose, vel)
        np.testing.assert_array_equal(fast.compute(q0, v), slow.compute(q0, v))
    assert fast.ee.target_velocity is velocity_array
    with pytest.raises(ConfigurationError, match="pose"):
        fast.set_target(pin.SE3(2.0 * np.eye(3), np.zeros(3)))
    with pytest.raises(ConfigurationError, match="velocity"):
        fast.set_target(start, np.full(6, np.nan))
