import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import arms
from robots.bridge import StateBridge
from wbc_qp.controllers import ArmController
from wbc_qp.model import RobotModel


def _circle(t, center, w=2 * np.pi * 0.25, amp=0.05):
    a = np.array([amp, amp, 0.5 * amp])
    p = center + a * np.array([np.sin(w * t), np.cos(w * t) - 1, np.sin(2 * w * t)])
    dp = a * np.array([w * np.cos(w * t), -w * np.sin(w * t), 2 * w * np.cos(2 * w * t)])
    ddp = a * np.array(
        [-w * w * np.sin(w * t), -w * w * np.cos(w * t), -4 * w * w * np.sin(2 * w * t)]
    )
    return p, dp, ddp


@pytest.mark.parametrize("name", ["panda", "ur5", "z1"])
def test_fixed_base_arm_tracks_moving_pose_under_torque_control(name):
    info = arms.arm_info(name)
    pin_model = arms.load_pinocchio(name)
    model = arms.load_mujoco(name)
    data = mujoco.MjData(model)
    bridge = StateBridge(pin_model, model)
    q0 = arms.ready_configuration(name)
    bridge.to_mujoco(q0, qpos=data.qpos, qvel=data.qvel)
    mujoco.mj_forward(model, data)
    robot = RobotModel(pin_model)
    # the Z1's simulated joint friction (1-2 N m) needs the integral term
    ctl = ArmController(robot, info.ee_frame, q0, dt=model.opt.timestep, ee_ki=5000.0)
    robot.update(q0, np.zeros(robot.nv))
    start = robot.frame_placement(ctl.ee.frame_id).copy()
    errors, moved = [], []
    for i in range(2500):  # 5 s
        p, dp, ddp = _circle(i * model.opt.timestep, start.translation)
        ctl.set_target(pin.SE3(start.rotation, p), np.r_[dp, 0, 0, 0], np.r_[ddp, 0, 0, 0])
        q, v = bridge.to_pinocchio(data.qpos, data.qvel)
        tau = np.zeros(robot.nv)
        tau[robot.actuated_v] = ctl.compute(q, v)
        assert ctl.last is not None, "QP failed"
        bridge.ctrl_from_tau(tau, data.ctrl)
        mujoco.mj_step(model, data)
        if i >= 250:  # after the first 0.5 s transient
            errors.append(np.linalg.norm(data.site(info.ee_frame).xpos - p))
            moved.append(np.linalg.norm(data.site(info.ee_frame).xpos - start.translation))
    assert max(errors) < 2e-3
    assert max(moved) > 0.05  # it really followed the moving target
