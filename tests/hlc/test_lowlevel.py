"""Low-level backends: the shared interface, then per-backend tracking.

Tolerances were measured on the scenes below (seeded) and leave a margin; the measured
values are in the comments.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hlc.lowlevel import LOWLEVELS, LowLevelCommand, make_lowlevel
from robots.b1z1 import constants as c
from robots.b1z1 import gripper as gp

# Backends that take the 9-D command (the non-phased ablation has its own tests).
BACKENDS = sorted(n for n, cls in LOWLEVELS.items() if cls.action_dim == 9)
CFG: dict[str, dict] = {}
#: Per-backend tolerances: EE tracking after a 2 cm + 2 cm delta [m], base drift over
#: 0.5 s standing after a 0.5 s settle [m], and forward distance of 1 s at 0.4 m/s [m].
TOL = {
    "kinematic": {"ee_delta": 0.002, "stand": 1e-4, "walk": (0.39, 0.41)},
    "qp": {"ee_delta": 0.006, "stand": 0.005, "walk": (0.25, 0.5)},
    "qp+rl": {"ee_delta": 0.006, "stand": 0.005, "walk": (0.25, 0.5)},
    # rl: the EE target lives in the heading frame of the measured base, which creeps
    # ~1.5 cm when the arm moves (measured 15-16 mm with the shipped DAgger+PPO policy,
    # 6-8 mm with DAgger alone: PPO trained with the arm held still)
    "rl": {"ee_delta": 0.02, "stand": 0.005, "walk": (0.2, 0.5)},
}
#: Top-down grasp orientation of the gripperStator frame: fingers (x) down, jaws
#: closing along world x (as on the grasp bench, tests/robots/test_gripper_grasp.py).
R_DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


@pytest.fixture(scope="module", params=BACKENDS)
def backend(request):
    """A backend with its scene built and bound (plane, 0.3 m table, seeded object)."""
    ll = make_lowlevel(request.param, **CFG.get(request.param, {}))
    scene = ll.build_scene("plane", 0.3, "cuboidal", 5)
    ll.bind(scene)
    return ll, scene


@pytest.fixture(scope="module")
def kinematic():
    ll = make_lowlevel("kinematic", **CFG.get("kinematic", {}))
    scene = ll.build_scene("plane", 0.0, None, 0)
    ll.bind(scene)
    return ll, scene


def _new_data(scene, ll, pose=(0.0, 0.0, 0.0), non_full_body=False):
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.model.key(c.STAND_KEY).id)
    ll.reset(data, pose, non_full_body=non_full_body)
    return data


def _run(ll, data, command, seconds):
    status = None
    for _ in range(round(seconds / 0.1)):
        status = ll.step(data, command, 0.1)
    return status


def _drive(ll, data, pos, rot, gripper=0.0, max_steps=80, settle=3):
    """Command clipped deltas (2 cm, 0.06 rad per 0.1 s) until the target is at (pos, rot).

    Assumes the command frame has zero yaw (deltas are then world deltas).
    """
    for _ in range(max_steps):
        p, R = ll.ee_target()
        dp = np.clip(pos - p, -0.02, 0.02)
        dr = pin.log3(rot @ R.T)
        n = np.linalg.norm(dr)
        dr = dr * min(1.0, 0.06 / max(n, 1e-12))
        ll.step(data, LowLevelCommand(np.r_[dp, dr], gripper=gripper), 0.1)
        if np.linalg.norm(pos - p) < 1e-6 and n < 1e-6:
            break
    _run(ll, data, LowLevelCommand(gripper=gripper), 0.1 * settle)


def _pitch(quat):
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return float(np.arcsin(-R[6]))


# ---------------------------------------------------------------------- interface
def test_unknown_backend_lists_the_allowed_names():
    with pytest.raises(ValueError, match=r"unknown low level 'nope'; allowed: \[.*'kinematic'"):
        make_lowlevel("nope")
    assert {"kinematic", "qp"} <= set(LOWLEVELS)


@pytest.mark.parametrize("field", ["ee_delta", "v_x", "yaw_rate", "gripper"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_command_names_the_field(field, bad):
    kwargs = {"ee_delta": np.zeros(6), "v_x": 0.0, "yaw_rate": 0.0, "gripper": 0.0}
    if field == "ee_delta":
        kwargs[field] = np.array([0.0, 0.0, bad, 0.0, 0.0, 0.0])
    else:
        kwargs[field] = bad
    with pytest.raises(ValueError, match=f"^{field} must be finite"):
        LowLevelCommand(**kwargs)


def test_command_clipping_and_shape():
    cmd = LowLevelCommand(np.ones(6), v_x=2.0, yaw_rate=-3.0, gripper=7.0)
    assert (cmd.v_x, cmd.yaw_rate, cmd.gripper) == (0.6, -1.0, 1.0)
    assert cmd.close_gripper and cmd.moving
    with pytest.raises(ValueError, match=r"ee_delta must have shape \(6,\)"):
        LowLevelCommand(np.zeros(5))
    a = LowLevelCommand.from_array(np.arange(9.0) * 0.01)
    assert a.ee_delta.tolist() == pytest.approx([0, 0.01, 0.02, 0.03, 0.04, 0.05])
    assert (a.v_x, a.yaw_rate, a.gripper) == pytest.approx((0.06, 0.07, 0.08))
    assert a.as_array() == pytest.approx(np.arange(9.0) * 0.01)
    assert a != LowLevelCommand.from_array(a.as_array())  # identity, not field-wise
    hash(a)


# ---------------------------------------------------------------------- every backend
def test_smoke_shapes_and_finite(backend):
    ll, scene = backend
    data = _new_data(scene, ll, (0.1, -0.05, 0.2))
    status = ll.step(data, LowLevelCommand(np.full(6, 0.01), 0.2, 0.3, 1.0), 0.1)
    assert status.ok and status.status == "ok"
    assert ll.n_steps(0.1) == round(0.1 / ll.physics_dt)
    q, v = ll.joint_state(data)
    pos, quat = ll.base_pose(data)
    lin, ang = ll.base_velocity(data)
    ee_p, ee_R = ll.ee_pose(data)
    t_p, t_R = ll.ee_target()
    shapes = [x.shape for x in (q, v, pos, quat, lin, ang, ee_p, ee_R, t_p, t_R)]
    assert shapes == [(19,), (19,), (3,), (4,), (3,), (3,), (3,), (3, 3), (3,), (3, 3)]
    for x in (q, v, pos, quat, lin, ang, ee_p, ee_R, t_p, t_R, data.qpos, data.qvel):
        assert np.isfinite(x).all()
    assert 0.0 <= ll.gripper_opening(data) <= 1.0
    assert not ll.fallen(data)
    assert status.info["body_contact"] is False
    with pytest.raises(ValueError, match="duration must be finite"):
        ll.step(data, LowLevelCommand(), math.nan)


def test_reset_stands_on_the_ground_at_the_pose(backend):
    ll, scene = backend
    data = _new_data(scene, ll, (0.2, 0.1, 0.5))
    pos, quat = ll.base_pose(data)
    assert pos == pytest.approx([0.2, 0.1, c.STAND_BASE_HEIGHT], abs=1e-6)
    assert quat == pytest.approx([math.cos(0.25), 0, 0, math.sin(0.25)], abs=1e-6)
    feet = [data.site_xpos[scene.model.site(f).id][2] for f in c.FOOT_FRAMES]
    assert feet == pytest.approx([c.FOOT_RADIUS] * 4, abs=0.002)
    assert ll.gripper_opening(data) == pytest.approx(1.0)
    p, R = ll.ee_pose(data)
    t_p, t_R = ll.ee_target()
    assert p == pytest.approx(t_p, abs=1e-9) and R == pytest.approx(t_R, abs=1e-9)
    assert np.abs(data.qvel).max() == 0.0


def test_standing_still_holds_base_and_ee(backend):
    ll, scene = backend
    data = _new_data(scene, ll)
    _run(ll, data, LowLevelCommand(), 0.5)  # the qp controller settles first
    p0, _ = ll.base_pose(data)
    status = _run(ll, data, LowLevelCommand(), 0.5)
    assert status.ok
    p1, _ = ll.base_pose(data)
    assert np.linalg.norm(p1 - p0) < TOL[ll.name]["stand"]
    ee, _ = ll.ee_pose(data)
    assert np.linalg.norm(ee - ll.ee_target()[0]) < 0.005


def test_ee_delta_moves_the_ee_by_the_delta(backend):
    # measured: kinematic 0.35 mm, qp ~2 mm after 0.5 s
    ll, scene = backend
    data = _new_data(scene, ll)
    _run(ll, data, LowLevelCommand(), 0.2)
    e0, _ = ll.ee_pose(data)
    ll.step(data, LowLevelCommand(np.array([0.02, 0.0, 0.02, 0.0, 0.0, 0.0])), 0.1)
    _run(ll, data, LowLevelCommand(), 0.4)
    e1, _ = ll.ee_pose(data)
    assert np.linalg.norm(e1 - e0 - [0.02, 0.0, 0.02]) < TOL[ll.name]["ee_delta"]


def test_walking_forward(backend):
    # measured: kinematic 0.39996 m, qp 0.394 m
    ll, scene = backend
    data = _new_data(scene, ll, (-0.3, 0.0, 0.0))
    p0, _ = ll.base_pose(data)
    status = _run(ll, data, LowLevelCommand(v_x=0.4), 1.0)
    assert status.ok
    p1, _ = ll.base_pose(data)
    lo, hi = TOL[ll.name]["walk"]
    assert lo < p1[0] - p0[0] < hi
    assert abs(p1[1] - p0[1]) < 0.03
    lin, _ = ll.base_velocity(data)
    assert lin[0] == pytest.approx(0.4, abs=0.15)
    # the EE target walked with the command frame
    assert ll.ee_target()[0][0] - p1[0] == pytest.approx(0.576, abs=0.03)


# ---------------------------------------------------------------------- kinematic
def test_kinematic_turns_with_the_yaw_rate(kinematic):
    ll, scene = kinematic
    data = _new_data(scene, ll)
    _run(ll, data, LowLevelCommand(v_x=0.3, yaw_rate=0.5), 1.0)
    pos, quat = ll.base_pose(data)
    yaw = 2 * math.atan2(quat[3], quat[0])
    assert yaw == pytest.approx(0.5, abs=0.005)
    # exact arc: x = v / w sin(w t), y = v / w (1 - cos(w t))
    assert pos[:2] == pytest.approx([0.6 * math.sin(0.5), 0.6 * (1 - math.cos(0.5))], abs=0.003)
    feet = [data.site_xpos[scene.model.site(f).id][2] for f in c.FOOT_FRAMES]
    assert feet == pytest.approx([c.FOOT_RADIUS] * 4, abs=0.005)


@pytest.mark.parametrize("non_full_body", [False, True])
def test_kinematic_low_target_needs_the_full_body(kinematic, non_full_body):
    # measured: full body reaches it within 4 mm, base at 0.35 m pitched 0.10 rad;
    # arm only stops at the reach set's 0.50 m floor, base at 0.5277 m, pitch 0
    ll, scene = kinematic
    data = _new_data(scene, ll, non_full_body=non_full_body)
    goal = np.array([0.6, 0.0, 0.15])
    rot = pin.exp3(np.array([0.0, 1.2, 0.0])) @ ll.ee_target()[1]
    _drive(ll, data, goal, rot, max_steps=60, settle=5)
    ee, _ = ll.ee_pose(data)
    pos, quat = ll.base_pose(data)
    if non_full_body:
        assert ee[2] > 0.45
        assert pos[2] == pytest.approx(c.STAND_BASE_HEIGHT, abs=0.01)
        assert abs(_pitch(quat)) < 0.02
    else:
        assert np.linalg.norm(ee - goal) < 0.01
        assert pos[2] < c.STAND_BASE_HEIGHT - 0.1 or abs(_pitch(quat)) > 0.05
    feet = [data.site_xpos[scene.model.site(f).id] for f in c.FOOT_FRAMES]
    assert [f[2] for f in feet] == pytest.approx([c.FOOT_RADIUS] * 4, abs=0.005)


def test_kinematic_base_height_and_pitch_stay_in_bounds(kinematic):
    # Down, down, down with the gripper level: without hard base bounds the IK squatted
    # the base to 0.23 m (the reach set's floor moves down with the shoulder) instead of
    # stopping at the height bound.
    ll, scene = kinematic
    data = _new_data(scene, ll)
    lo, hi = ll.cfg.height_bounds
    for _ in range(40):
        ll.step(data, LowLevelCommand(np.array([0.0, 0.0, -0.02, 0.0, 0.0, 0.0])), 0.1)
        pos, quat = ll.base_pose(data)
        assert lo - 0.01 <= pos[2] <= hi + 0.01
        assert abs(_pitch(quat)) <= ll.cfg.pitch_limit + 0.02
    assert pos[2] < lo + 0.02  # it did squat to the bound


def test_kinematic_grasps_and_lifts_an_object():
    # measured (seed 5, a 4.4 cm x 5.6 cm x 3.3 cm box of 0.22 kg): rise 0.099 m,
    # 1.7 mm slip in the hand over the lift; ~2 s
    ll = make_lowlevel("kinematic", **CFG.get("kinematic", {}))
    scene = ll.build_scene("plane", 0.3, "cuboidal", 5)
    ll.bind(scene)
    m = scene.model
    data = _new_data(scene, ll)
    mujoco.mj_forward(m, data)
    geom, body = m.geom("object_geom0"), m.body("object").id
    center = data.geom_xpos[geom.id].copy()
    ll.reset(data, (center[0] - 0.6, center[1], 0.0))
    # grasp across the box's narrow horizontal side, as deep as the table allows
    Rg = data.geom_xmat[geom.id].reshape(3, 3)
    half = m.geom_size[geom.id]
    vert = int(np.argmax(np.abs(Rg[2])))
    narrow = min((i for i in range(3) if i != vert), key=lambda i: half[i])
    width, height = 2 * half[narrow], 2 * half[vert]
    axis = Rg[:, narrow] * np.sign(Rg[0, narrow])
    phi = math.atan2(axis[1], axis[0])
    rot = pin.exp3(np.array([0.0, 0.0, phi])) @ R_DOWN
    depth = max(gp.TIP_X + 0.004 - height / 2, gp.PALM_FRONT_X + 0.003 + height / 2)
    grasp = center - rot @ np.array([depth, 0.0, gp.LOWER_PAD_Z + width / 2 + 0.004])
    _drive(ll, data, grasp + [0, 0, 0.08], rot, settle=2)
    _drive(ll, data, grasp, rot, settle=3)
    assert np.linalg.norm(ll.ee_pose(data)[0] - grasp) < 0.003
    z0 = data.xpos[body][2]
    _run(ll, data, LowLevelCommand(gripper=1.0), 0.8)
    assert data.qpos[m.joint(c.GRIPPER_JOINT).qposadr[0]] == pytest.approx(
        gp.closing_angle(width), abs=0.05
    )
    _drive(ll, data, grasp + [0, 0, 0.10], rot, gripper=1.0, settle=10)
    assert data.xpos[body][2] - z0 == pytest.approx(0.10, abs=0.01)
    assert ll.gripper_opening(data) < 0.5


def test_kinematic_table_stops_the_base():
    # measured: the front feet meet the pedestal at base x ~0.5 m, the calves the top's
    # edge (x 0.73 m) at ~0.72 m; without force-limited servos the base went through
    ll = make_lowlevel("kinematic", **CFG.get("kinematic", {}))
    scene = ll.build_scene("plane", 0.3, None, 0)
    ll.bind(scene)
    data = _new_data(scene, ll)
    contact = False
    for _ in range(40):
        status = ll.step(data, LowLevelCommand(v_x=0.4), 0.1)
        contact |= status.info["body_contact"]
    assert contact and status.info["resyncs"] > 0
    pos, _ = ll.base_pose(data)
    assert pos[0] < 0.8  # told to walk 1.6 m
    # no wind-up: backing off moves the base back at once
    _run(ll, data, LowLevelCommand(v_x=-0.4), 1.0)
    assert ll.base_pose(data)[0][0] < pos[0] - 0.3


# ---------------------------------------------------------------------- qp
def test_qp_options_non_full_body_and_decimation():
    ll = make_lowlevel("qp", decimation=2)
    scene = ll.build_scene("plane", 0.0, None, 0)
    ll.bind(scene)
    data = _new_data(scene, ll, non_full_body=True)
    assert ll.wbc.controller.non_full_body
    status = _run(ll, data, LowLevelCommand(v_x=0.3), 0.5)
    assert status.ok and status.info["qp_failures"] == 0
    assert ll.base_pose(data)[0][0] > 0.05
    with pytest.raises(ValueError, match=r"decimation must be an integer in \[1, 4\]"):
        make_lowlevel("qp", decimation=0)


def test_grasp_point_lies_between_the_jaws(backend):
    ll, scene = backend
    data = _new_data(scene, ll)
    m = scene.model
    p = ll.grasp_point(data)
    lower = data.geom_xpos[m.geom("gripper_lower_jaw").id]
    ee, R = ll.ee_pose(data)
    local = R.T @ (p - ee)
    assert local == pytest.approx([0.1185, 0.0, 0.021], abs=1e-6)
    assert np.linalg.norm(p - lower) < 0.05


def test_kinematic_is_deterministic_and_checks_its_scene(kinematic):
    ll, scene = kinematic
    runs = []
    for _ in range(2):
        data = _new_data(scene, ll, (0.1, 0.0, 0.1))
        cmd = LowLevelCommand(np.full(6, 0.01), 0.3, 0.2, 1.0)
        _run(ll, data, cmd, 0.5)
        runs.append(data.qpos.copy())
    assert np.array_equal(runs[0], runs[1])
    qp_scene = make_lowlevel("qp").build_scene("plane", 0.0, None, 0)
    with pytest.raises(ValueError, match="needs a scene from its build_scene"):
        ll.bind(qp_scene)
    with pytest.raises(ValueError, match="needs a free-base scene"):
        make_lowlevel("qp").bind(scene)
    ll.bind(scene)


def test_kinematic_terrain_memo_and_servo_frequency():
    from hlc.lowlevel.kinematic import _LastPointHeight
    from hlc.lowlevel.kinematic_config import KinematicConfig

    calls = []

    def height(x, y):
        calls.append((x, y))
        return np.asarray(x, float) * 0.1 + np.asarray(y, float)

    memo = _LastPointHeight(height)
    assert memo(1.0, 2.0) == pytest.approx(2.1) and memo(1.0, 2.0) == pytest.approx(2.1)
    assert memo(np.array([1.0, 3.0]), np.array([2.0, 0.0])) == pytest.approx([2.1, 0.3])
    assert memo(3.0, 0.0) == pytest.approx(0.3) and memo(1.0, 2.0) == pytest.approx(2.1)
    assert len(calls) == 4  # the repeated scalar point was answered from the memo
    with pytest.raises(ValueError, match="servo_frequency"):
        KinematicConfig(physics_dt=0.02, ik_dt=0.1)  # 80 rad/s x 20 ms > 1
    ll = make_lowlevel("kinematic", physics_dt=0.01)
    m = ll.build_scene("plane", 0.3, None, 0).model
    ref = make_lowlevel("kinematic").build_scene("plane", 0.3, None, 0).model
    # the same servo stiffness at twice the step (gains from the same frequency)
    assert np.allclose(m.actuator_gainprm[:, 0], ref.actuator_gainprm[:, 0], rtol=1e-9)
    assert m.opt.timestep == 0.01


def test_kinematic_ik_daqp_matches_proxqp_on_bounded_problems(kinematic):
    from dataclasses import replace

    from wbc_qp import ProxQPSolver
    from wbc_qp.solvers import DaqpSolver

    ll, scene = kinematic
    data = _new_data(scene, ll)
    rng = np.random.default_rng(0)
    several = 0
    for i in range(30):
        walk = i % 2 == 1
        cmd = LowLevelCommand(rng.uniform(-0.01, 0.01, 6), 0.3 * walk, 0.0, 0.0)
        _run(ll, data, cmd, 0.1)
        assert ll.ik.walking == walk and ll.ik.problem is not None
        p = ll.ik.problem  # the backend's last IK QP (its own buffers: copy them)
        p = replace(p, **{k: getattr(p, k).copy() for k in ("H", "g", "A", "b", "C", "l", "u")})
        # tight velocity bounds (zero inside them) make several bounds active
        p = replace(p, lb=np.maximum(p.lb, -rng.uniform(0.0, 0.05, p.n)))
        p = replace(p, ub=np.minimum(p.ub, rng.uniform(0.0, 0.05, p.n)))
        x = DaqpSolver().solve(p)
        ref = ProxQPSolver(eps_abs=1e-10).solve(p)
        assert x.ok and ref.ok
        active = (np.abs(x.x - p.lb) < 1e-9) | (np.abs(x.x - p.ub) < 1e-9)
        several += int(active.sum() > 2)
        assert p.violation(x.x) < 1e-9 and np.allclose(x.x, ref.x, atol=1e-5)
        assert p.objective(x.x) <= p.objective(ref.x) + 1e-7
    assert several >= 20


def test_kinematic_ik_build_equals_the_tasks_rows_assembled_from_scratch(kinematic):
    ll, scene = kinematic
    data = _new_data(scene, ll)
    rng = np.random.default_rng(1)
    ik = ll.ik
    for i in range(6):
        walk = i % 2 == 1
        cmd = LowLevelCommand(rng.uniform(-0.01, 0.01, 6), 0.3 * walk, 0.2 * walk, 0.0)
        _run(ll, data, cmd, 0.1)
        robot, qp = ik.robot, ik.qp
        built = qp.build(() if walk else None, copy=True)
        rows = [t.velocity_reference(robot) + (t.weight,) for t in qp.tasks if t.enabled]
        J = np.vstack([r[0] for r in rows])
        ref = np.concatenate([r[1] for r in rows])
        w = np.concatenate([r[2] for r in rows])
        H = J.T @ (w[:, None] * J) + qp.damping * np.eye(robot.nv)
        np.testing.assert_allclose(built.H, H, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(built.g, -(w[:, None] * J).T @ ref, rtol=1e-12, atol=1e-9)
        feet = [] if walk else [robot.frame_jacobian(robot.frame_id(f))[:3] for f in c.FOOT_FRAMES]
        A = np.vstack(feet) if feet else np.zeros((0, robot.nv))
        np.testing.assert_array_equal(built.A, A)
        C, lo, hi = ik.band.rows(robot)
        np.testing.assert_array_equal(built.C, C)
        np.testing.assert_array_equal(built.l, lo)
        assert np.all(built.lb <= 0.0) and np.all(built.ub >= 0.0)
        assert np.all(built.ub[6:] <= robot.v_max[6:]) and np.all(built.lb[6:] >= -robot.v_max[6:])


def test_kinematic_walking_queries_the_terrain_once_per_step(kinematic):
    ll, scene = kinematic
    data = _new_data(scene, ll)
    calls = []
    ground = ll._ground
    ll._ground = lambda x, y: calls.append(np.size(x)) or ground(x, y)
    try:
        for _ in range(5):
            ll.step(data, LowLevelCommand(np.zeros(6), 0.3, 0.2, 0.0), 0.1)
    finally:
        del ll._ground
    updates = -(-round(0.1 / ll.physics_dt) // ll._k)  # IK updates per 0.1 s step
    assert calls == [4 * updates] * 5  # every IK update's feet in one query


def test_benchmark_reports_cost_and_accuracy():
    from hlc.lowlevel.benchmark import measure

    result = measure("kinematic", steps=2)
    assert set(result) == {
        "stand ms/step",
        "walk ms/step",
        "delta err 0.1 s mm",
        "delta err 0.5 s mm",
        "walk 1 s err mm",
    }
    assert result["delta err 0.5 s mm"] < 1.0 and abs(result["walk 1 s err mm"]) < 5.0


@pytest.mark.parametrize("non_full_body", [False, True])
def test_qp_low_target_needs_the_full_body(non_full_body):
    # measured (decimation 2): full body reaches it to < 1 mm with the base at 0.336 m,
    # pitched 0.10 rad; arm only stops at the 0.50 m floor, base 0.527 m, pitch 0; ~2 s
    ll = make_lowlevel("qp", decimation=2)
    scene = ll.build_scene("plane", 0.0, None, 0)
    ll.bind(scene)
    data = _new_data(scene, ll, non_full_body=non_full_body)
    goal = np.array([0.6, 0.0, 0.15])
    rot = pin.exp3(np.array([0.0, 1.2, 0.0])) @ ll.ee_target()[1]
    _drive(ll, data, goal, rot, max_steps=60, settle=0)
    status = _run(ll, data, LowLevelCommand(), 0.1)
    assert status.ok and status.info["qp_failures"] == 0
    # the accumulated target was clipped to the reach set (no wind-up)
    assert ll.ee_target()[0][2] == pytest.approx(0.5 if non_full_body else 0.15, abs=1e-4)
    ee, _ = ll.ee_pose(data)
    pos, quat = ll.base_pose(data)
    if non_full_body:
        assert ee[2] > 0.45
        assert pos[2] == pytest.approx(c.STAND_BASE_HEIGHT, abs=0.02)
        assert abs(_pitch(quat)) < 0.03
    else:
        assert np.linalg.norm(ee - goal) < 0.02
        assert pos[2] < c.STAND_BASE_HEIGHT - 0.1 or abs(_pitch(quat)) > 0.05
