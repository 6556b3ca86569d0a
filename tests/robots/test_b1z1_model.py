import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import compare_engines

from robots import b1z1
from robots.b1z1 import constants as c
from robots.bridge import StateBridge


def test_pinocchio_model_facts():
    model = b1z1.load_pinocchio()
    assert (model.nq, model.nv) == (26, 25)
    assert model.joints[1].shortname() == "JointModelFreeFlyer"
    assert sum(i.mass for i in model.inertias) == pytest.approx(60.91, abs=0.01)
    for name in c.FOOT_FRAMES + (c.EE_FRAME, c.BASE_FRAME):
        assert model.existFrame(name)
    assert len(c.ACTUATED_JOINTS) == 19
    assert all(model.existJointName(j) for j in c.ACTUATED_JOINTS)
    # armature written into Pinocchio
    jid = model.getJointId("FL_calf_joint")
    assert model.armature[model.joints[jid].idx_v] == c.ARMATURE["FL_calf_joint"]


def test_stand_configuration_feet_on_ground():
    model = b1z1.load_pinocchio()
    data = model.createData()
    q = b1z1.stand_configuration(model)
    pin.framesForwardKinematics(model, data, q)
    for f in c.FOOT_FRAMES:
        z = data.oMf[model.getFrameId(f)].translation[2]
        assert z == pytest.approx(c.FOOT_RADIUS, abs=1e-3)


def test_engines_agree_on_random_states(b1z1_robot_model):
    model = b1z1.load_pinocchio()
    bridge = StateBridge(model, b1z1_robot_model)
    pos, m_rel, nle_rel = compare_engines(
        model, b1z1_robot_model, bridge, c.FOOT_FRAMES + (c.EE_FRAME,), n=100, seed=1
    )
    assert pos < 1e-9
    assert m_rel < 1e-4
    assert nle_rel < 1e-4


def test_total_mass_agrees(b1z1_robot_model):
    model = b1z1.load_pinocchio()
    assert b1z1_robot_model.body_mass.sum() == pytest.approx(
        sum(i.mass for i in model.inertias), rel=1e-9
    )


def test_bridge_roundtrip_and_velocity_frames(b1z1_robot_model):
    model = b1z1.load_pinocchio()
    bridge = StateBridge(model, b1z1_robot_model)
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = rng.normal(size=model.nv)
    qpos, qvel = bridge.to_mujoco(q, v)
    # quaternion order: MuJoCo wxyz, Pinocchio xyzw
    np.testing.assert_allclose(qpos[3:7], [q[6], q[3], q[4], q[5]], atol=1e-12)
    # MuJoCo linear velocity is world-frame: the base origin's world velocity
    data = mujoco.MjData(b1z1_robot_model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(b1z1_robot_model, data)
    pdata = model.createData()
    pin.forwardKinematics(model, pdata, q, v)
    world_lin = pdata.oMi[1].rotation @ pdata.v[1].linear
    np.testing.assert_allclose(qvel[0:3], world_lin, atol=1e-12)
    q2, v2 = bridge.to_pinocchio(qpos, qvel)
    np.testing.assert_allclose(q2, q, atol=1e-12)
    np.testing.assert_allclose(v2, v, atol=1e-12)


def test_bridge_rejects_wrong_sizes(b1z1_robot_model):
    bridge = StateBridge(b1z1.load_pinocchio(), b1z1_robot_model)
    with pytest.raises(ValueError, match="qpos must have shape"):
        bridge.q_from_mujoco(np.zeros(3))
    with pytest.raises(ValueError, match="q must have shape"):
        bridge.to_mujoco(np.zeros(5))


def test_bridge_rejects_model_without_joint():
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body()
    body.add_freejoint(name="root_joint")
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    with pytest.raises(ValueError, match="no joint named"):
        StateBridge(b1z1.load_pinocchio(), spec.compile())


def test_mujoco_model_contents(b1z1_robot_model):
    m = b1z1_robot_model
    assert m.nu == 19
    model = b1z1.load_pinocchio()
    for i in range(m.nu):
        joint = m.joint(m.actuator_trnid[i, 0]).name
        effort = model.effortLimit[model.joints[model.getJointId(joint)].idx_v]
        np.testing.assert_allclose(m.actuator_ctrlrange[i], [-effort, effort])
    # no mesh geometry in the robot's collision model
    assert not np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH)
    for name in c.CAMERAS + c.FOOT_FRAMES + (c.EE_FRAME, c.IMU_FRAME):
        assert m.site(name).id >= 0
    for name in (c.IMU_GYRO, c.IMU_ACC, c.IMU_QUAT) + c.FOOT_TOUCH:
        assert m.sensor(name).id >= 0
    # URDF arm damping/friction simulated; legs take none
    assert m.joint("joint2").damping[0] == pytest.approx(2.0)
    assert m.joint("joint2").frictionloss[0] == pytest.approx(2.0)
    assert m.joint("FL_calf_joint").damping[0] == 0.0


def test_foot_geom_ids_name_the_four_feet_and_report_a_missing_one(b1z1_robot_model):
    ids = b1z1.foot_geom_ids(b1z1_robot_model)
    assert [b1z1_robot_model.geom(i).name for i in ids] == [f"{leg}_foot_0" for leg in c.LEGS]
    # the sphere at the calf's end
    assert all(b1z1_robot_model.geom_type[i] == mujoco.mjtGeom.mjGEOM_SPHERE for i in ids)
    spec = b1z1.robot_spec()
    spec.delete(spec.geom("RL_foot_0"))
    footless = spec.compile()
    ids = b1z1.foot_geom_ids(footless)
    assert ids[c.LEGS.index("RL")] == -1 and (np.delete(ids, c.LEGS.index("RL")) >= 0).all()
    with pytest.raises(ValueError, match="RL_foot_0"):
        b1z1.foot_geom_ids(footless, required=True)


def test_bridge_kernel_matches_the_reference_path(b1z1_robot_model):
    from wbc_qp import _compiled

    bridge = StateBridge(b1z1.load_pinocchio(), b1z1_robot_model)
    rng = np.random.default_rng(7)
    for scale in (1.0, 1.3):  # a unit quaternion and one MuJoCo has not normalized yet
        qpos = rng.normal(size=bridge.nq_mj)
        qpos[3:7] *= scale / np.linalg.norm(qpos[3:7])
        qvel = rng.normal(size=bridge.nv_mj)
        fast = bridge.to_pinocchio(qpos, qvel)
        with _compiled.reference_path():
            ref = bridge.to_pinocchio(qpos, qvel)
        for a, b in zip(fast, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)
    assert fast[0] is not bridge.to_pinocchio(qpos, qvel)[0]  # new arrays every call
    with pytest.raises(ValueError, match="qvel must have shape"):
        bridge.to_pinocchio(qpos, qvel[:-1])  # a wrong size takes the checked path


def test_actuated_ctrl_map_writes_what_ctrl_from_tau_writes(b1z1_robot_model):
    from wbc_qp.model import RobotModel

    pin_model = b1z1.load_pinocchio()
    bridge = StateBridge(pin_model, b1z1_robot_model)
    robot = RobotModel(pin_model, actuated_joints=c.ACTUATED_JOINTS)
    rng = np.random.default_rng(3)
    tau = rng.normal(size=robot.na)
    full = np.zeros(pin_model.nv)
    full[robot.actuated_v] = tau
    want = bridge.ctrl_from_tau(full)
    ctrl_idx, tau_idx, zero_idx = bridge.actuated_ctrl_map(robot.actuated_v)
    got = rng.normal(size=b1z1_robot_model.nu)  # stale values: all overwritten
    got[ctrl_idx] = tau[tau_idx]
    got[zero_idx] = 0.0
    np.testing.assert_array_equal(got, want)
    # actuators on coordinates not in the actuated set get zero, as from the full vector
    some = robot.actuated_v[:5]
    ctrl_idx, tau_idx, zero_idx = bridge.actuated_ctrl_map(some)
    assert zero_idx.size == b1z1_robot_model.nu - 5 and ctrl_idx.size == 5
    full = np.zeros(pin_model.nv)
    full[some] = tau[:5]
    got = np.full(b1z1_robot_model.nu, np.nan)
    got[ctrl_idx] = tau[:5][tau_idx]
    got[zero_idx] = 0.0
    np.testing.assert_array_equal(got, bridge.ctrl_from_tau(full))


_TWO_JOINT_URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="wheel" type="continuous"><parent link="base"/><child link="a"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="elbow" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/></joint>
</robot>
"""

_TWO_JOINT_MJCF = """<mujoco><worldbody>
  <body name="a"><joint name="wheel" type="hinge" axis="0 0 1"/>
    <geom type="sphere" size="0.05"/>
    <body name="b" pos="0.3 0 0"><joint name="elbow" type="hinge" axis="0 1 0"/>
      <geom type="sphere" size="0.05"/></body></body>
</worldbody></mujoco>"""


def test_bridge_kernel_maps_continuous_and_revolute_joints_like_the_reference_path():
    from wbc_qp import _compiled

    pin_model = pin.buildModelFromXML(_TWO_JOINT_URDF)
    assert (pin_model.nq, pin_model.nv) == (3, 2)  # the continuous joint: cos, sin
    mj_model = mujoco.MjModel.from_xml_string(_TWO_JOINT_MJCF)
    bridge = StateBridge(pin_model, mj_model)
    qpos, qvel = np.array([2.5, -0.7]), np.array([0.3, -1.1])
    q, v = bridge.to_pinocchio(qpos, qvel)
    with _compiled.reference_path():
        q_ref, v_ref = bridge.to_pinocchio(qpos, qvel)
    np.testing.assert_allclose(q, q_ref, atol=1e-15)
    np.testing.assert_array_equal(v, v_ref)
    wheel = pin_model.joints[pin_model.getJointId("wheel")].idx_q
    np.testing.assert_allclose(q[wheel : wheel + 2], [np.cos(2.5), np.sin(2.5)], atol=1e-15)
    back_q, back_v = bridge.to_mujoco(q, v)
    np.testing.assert_allclose(back_q, qpos, atol=1e-12)
    np.testing.assert_array_equal(back_v, qvel)
