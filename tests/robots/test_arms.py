import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import compare_engines

from robots import arms
from robots.bridge import StateBridge
from robots.paths import robot_file, share_dir
from robots.urdf import build_mjspec, load_urdf


@pytest.mark.parametrize("name", sorted(arms.ARMS))
def test_arm_loads_into_both_engines_and_agrees(name):
    info = arms.arm_info(name)
    pin_model = arms.load_pinocchio(name)
    mj_model = arms.load_mujoco(name)
    bridge = StateBridge(pin_model, mj_model)
    assert mj_model.nu == pin_model.nv
    pos, m_rel, nle_rel = compare_engines(pin_model, mj_model, bridge, [info.ee_frame], 100, 7)
    assert pos < 1e-9
    assert m_rel < 1e-4
    assert nle_rel < 1e-4
    assert arms.ready_configuration(name).shape == (pin_model.nq,)


@pytest.mark.parametrize("name", sorted(arms.ARMS))
def test_arm_holds_ready_pose_with_pinocchio_gravity(name):
    # PD plus Pinocchio's gravity torque holds the MuJoCo arm: the engines agree on g(q)
    pin_model = arms.load_pinocchio(name)
    pin_data = pin_model.createData()
    model = arms.load_mujoco(name)
    bridge = StateBridge(pin_model, model)
    data = mujoco.MjData(model)
    q0 = arms.ready_configuration(name)
    bridge.to_mujoco(q0, qpos=data.qpos, qvel=data.qvel)
    for _ in range(1000):
        q, v = bridge.to_pinocchio(data.qpos, data.qvel)
        tau = pin.computeGeneralizedGravity(pin_model, pin_data, q) + 50 * (q0 - q) - 5 * v
        bridge.ctrl_from_tau(tau, data.ctrl)
        mujoco.mj_step(model, data)
    # the arm's simulated joint friction (Z1: 1-2 N m) leaves a small offset
    assert np.abs(data.qpos - q0).max() < 0.05


def test_unknown_arm_is_refused():
    with pytest.raises(ValueError, match="robot must be one of 'z1', 'panda', 'ur5'"):
        arms.load_mujoco("kuka")


def test_generic_urdf_loader_floating_base():
    # any URDF, here the bare B1 with a free flyer, through the same functions
    desc = load_urdf(
        robot_file("b1_description/urdf/b1.urdf"), floating_base=True, package_dirs=[share_dir()]
    )
    spec = build_mjspec(desc, site_frames=["FL_foot"])
    model = spec.compile()
    bridge = StateBridge(desc.model, model)
    pos, m_rel, nle_rel = compare_engines(desc.model, model, bridge, ["FL_foot"], 20, 0)
    assert pos < 1e-9 and m_rel < 1e-4 and nle_rel < 1e-4


def test_load_urdf_bad_path():
    with pytest.raises(ValueError, match="urdf_path must be an existing URDF file"):
        load_urdf("/nonexistent.urdf", floating_base=False)
