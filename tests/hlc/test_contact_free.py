"""The kinematic low level skips MuJoCo's physics only where no contact can happen."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hlc.lowlevel import LowLevelCommand, make_lowlevel
from hlc.lowlevel.contact_free import ContactFreeCheck
from hlc.lowlevel.kinematic_config import KinematicConfig
from hlc.lowlevel.lone_joint import LoneJoint
from robots.b1z1 import constants as c

STEPS = 20  # physics steps per 0.1 s step


def _robot(skip: bool, x0: float, lone_gripper: bool = False):
    ll = make_lowlevel("kinematic", skip_free_physics=skip, lone_gripper=lone_gripper)
    scene = ll.build_scene("plane", 0.3, "cuboidal", 5)
    ll.bind(scene)
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.model.key(c.STAND_KEY).id)
    ll.reset(data, (x0, 0.0, 0.0))
    return ll, scene, data


def _commands(n: int, seed: int = 0) -> list[LowLevelCommand]:
    rng = np.random.default_rng(seed)
    scale = np.array([0.02, 0.02, 0.02, 0.06, 0.06, 0.06])
    return [
        LowLevelCommand(
            rng.uniform(-1, 1, 6) * scale, v_x=0.2 * (k >= n // 2), gripper=float(k >= 5)
        )
        for k in range(n)
    ]


@pytest.mark.parametrize("lone_gripper", [False, True])
def test_free_space_skips_the_physics_and_matches_it(lone_gripper):
    # measured: skipped until the gripper is told to close, then physics while it closes
    # (~1.1 s), skipped again once it is still; with lone_gripper every step is skipped,
    # the closing gripper's joint simulated alone (LoneJoint): its path within 1e-3 rad of
    # the physics' while it closes. Either way then joints within 4e-4 rad, the gripper
    # 0.010 rad (held where it settled; the physics creeps on), base 5e-6 m, EE 0.15 mm
    runs = []
    grip = c.ACTUATED_JOINTS.index(c.GRIPPER_JOINT)
    for skip in (True, False):
        ll, scene, data = _robot(skip, -1.2, lone_gripper)  # table front edge ~0.7 m ahead
        ll.step(data, LowLevelCommand(), 0.5)  # the object settles
        skipped, path = [], []
        for cmd in _commands(20):
            status = ll.step(data, cmd, 0.1)
            assert status.ok
            skipped.append(status.info["physics_skipped"])
            path.append(ll.joint_state(data)[0][grip])
        q, _ = ll.joint_state(data)
        runs.append((skipped, np.array(path), q, ll.base_pose(data)[0], ll.ee_pose(data)[0]))
    (skipped, path, q, base, ee), (phys_skipped, path_ref, q_ref, base_ref, ee_ref) = runs
    if lone_gripper:
        assert skipped == [STEPS] * 20
    else:
        assert skipped[:5] == [STEPS] * 5 and skipped[5:8] == [0] * 3
        assert skipped[-3:] == [STEPS] * 3
    assert phys_skipped == [0] * 20
    assert path_ref[4] < -1.19 and path_ref[9] > -0.2  # closing over steps 5-9
    assert np.abs(path - path_ref)[:14].max() < 2e-3
    others = np.arange(len(q)) != grip
    assert np.abs(q - q_ref)[others].max() < 2e-3
    assert abs(q[grip] - q_ref[grip]) < 0.03
    assert np.linalg.norm(base - base_ref) < 1e-3
    assert np.linalg.norm(ee - ee_ref) < 2e-3


def test_lone_joint_checks_its_joint_and_answers_from_its_arguments():
    ll, scene, _ = _robot(True, 0.0)
    m = scene.model
    lone = LoneJoint(m, c.GRIPPER_JOINT, c.GRIPPER_JOINT)
    assert LoneJoint(m, c.GRIPPER_JOINT, c.GRIPPER_JOINT).model is lone.model  # shared
    closing = lone.step(c.GRIPPER_OPEN, 0.0, c.GRIPPER_OPEN, 3.0, 20)
    lone.step(-0.3, 1.0, -0.2, -3.0, 7)  # another state in between
    assert lone.step(c.GRIPPER_OPEN, 0.0, c.GRIPPER_OPEN, 3.0, 20) == closing
    q, v, act = closing
    assert act == pytest.approx(c.GRIPPER_OPEN + 3.0 * 0.1)  # the ramp at 3 rad/s
    assert c.GRIPPER_OPEN < q < act and v > 0  # the jaw follows behind it
    with pytest.raises(ValueError, match="hinge"):
        LoneJoint(m, "base_x", c.GRIPPER_JOINT)
    with pytest.raises(ValueError, match="children"):
        LoneJoint(m, c.ARM_JOINTS[0], c.ARM_JOINTS[0])
    with pytest.raises(ValueError, match="must drive"):
        LoneJoint(m, c.GRIPPER_JOINT, c.ARM_JOINTS[0])


def test_near_the_table_the_physics_runs():
    # walking into the table: the legs meet it (tests/hlc/test_lowlevel.py checks the
    # stop); here the steps near it must not skip
    ll, scene, data = _robot(True, 0.0)
    ll.step(data, LowLevelCommand(), 0.5)
    skipped, contact = [], []
    for _ in range(30):
        status = ll.step(data, LowLevelCommand(v_x=0.4), 0.1)
        skipped.append(status.info["physics_skipped"])
        contact.append(status.info["body_contact"])
    assert skipped[0] == STEPS  # far: skipped
    first = contact.index(True)
    assert all(s < STEPS for s in skipped[first - 1 :])  # from the step before contact


def test_check_sees_contacts_the_margins_and_an_unsupported_object():
    ll, scene, data = _robot(True, -1.2)
    ll.step(data, LowLevelCommand(), 0.5)
    m = scene.model
    check = ContactFreeCheck(m, m.body(c.BASE_BODY).id, margin=0.02)
    assert check.at_rest(data)
    zero = np.zeros(check.robot.size)
    assert not check.touching(data, zero)
    # the table's front edge is ~0.7 m ahead of the nearest robot geom: a 1 m margin sees it
    assert check.touching(data, zero + 1.0)
    assert np.array_equal(m.geom_margin[check.robot], np.zeros(check.robot.size))  # restored
    obj = m.body("object")
    adr = int(m.body_dofadr[obj.id])
    data.qvel[adr] = 0.05  # sliding
    assert not check.at_rest(data)
    data.qvel[adr] = 0.0
    qadr = int(m.jnt_qposadr[m.body_jntadr[obj.id]])
    data.qpos[qadr + 2] += 0.2  # in the air: no support
    mujoco.mj_forward(m, data)
    assert not check.at_rest(data)
    travel = check.margins(np.zeros((2, 3)), np.array([[0.0, 0.0, 0.0], [0.0, 0.04, 0.0]]))
    assert travel == pytest.approx([0.02, 0.05])


def test_bad_margins_are_refused():
    with pytest.raises(ValueError, match="free_margin"):
        KinematicConfig(free_margin=-0.01)
    ll, scene, _ = _robot(True, 0.0)
    with pytest.raises(ValueError, match="margin"):
        ContactFreeCheck(scene.model, 1, margin=float("nan"))
