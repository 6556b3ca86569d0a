import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController


def _scene():
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return model, data


def _tilt_deg(data, model):
    base = model.body(b1z1.constants.BASE_BODY).id
    return float(np.degrees(np.arccos(np.clip(data.xmat[base, 8], -1, 1))))


def test_stands_holding_end_effector_at_five_targets():
    model, data = _scene()
    wbc = B1Z1WholeBodyController(model)
    targets = [
        (0.6, 0.0, 0.7),
        (0.65, 0.15, 0.55),
        (0.6, -0.15, 0.85),
        (0.7, 0.0, 0.45),
        (0.55, 0.25, 0.9),
    ]
    site = model.site(b1z1.constants.GRIPPER_STATOR_FRAME).id
    start = data.site_xpos[site].copy()
    for target in targets:  # 2 s each, 10 s in all
        wbc.controller.set_command(ee_target=pin.SE3(np.eye(3), np.array(target)))
        for _ in range(int(2.0 / model.opt.timestep)):
            out = wbc.step(data)
            assert out.status == "ok"
            mujoco.mj_step(model, data)
        assert not out.projected
        assert np.linalg.norm(data.site_xpos[site] - target) < 0.01, target
        assert _tilt_deg(data, model) < 40
    assert np.linalg.norm(data.site_xpos[site] - start) > 0.2  # it really moved


def test_walks_forward_and_turns_on_plane():
    model, data = _scene()
    wbc = B1Z1WholeBodyController(model)
    bridge = wbc.bridge
    vx, wz = [], []
    for i in range(int(10.0 / model.opt.timestep)):
        t = i * model.opt.timestep
        wbc.controller.set_command(v_x=0.4 if t > 0.5 else 0.0, yaw_rate=0.5 if t > 0.5 else 0.0)
        out = wbc.step(data)
        assert out.status == "ok"
        mujoco.mj_step(model, data)
        if t > 2.0:
            rot = bridge.base_rotation(data.qpos)
            vx.append((rot.T @ data.qvel[:3])[0])
            wz.append(data.qvel[5])
        assert data.qpos[2] > 0.3, "fell"
    rmse = np.sqrt(np.mean((np.array(vx) - 0.4) ** 2))
    assert rmse < 0.1
    assert np.sqrt(np.mean((np.array(wz) - 0.5) ** 2)) < 0.1
    assert np.hypot(*data.qpos[:2]) > 1.0  # it walked


def _hold_target(target, non_full_body, seconds=3.0):
    model, data = _scene()
    wbc = B1Z1WholeBodyController(model, non_full_body=non_full_body)
    limit = np.degrees(wbc.controller.cfg.pitch_limit)
    wbc.controller.set_command(ee_target=pin.SE3(np.eye(3), np.array(target)))
    for i in range(int(seconds / model.opt.timestep)):
        out = wbc.step(data)
        mujoco.mj_step(model, data)
        assert out.status == "ok"
        assert _tilt_deg(data, model) < limit + 5.0
        touch = [data.sensor(n).data[0] for n in b1z1.constants.FOOT_TOUCH]
        if i > 25:  # contacts settle after the reset
            assert sum(t > 1.0 for t in touch) >= 3, "a foot pair lifted: tipping"
    return out


UNREACHABLE = [(1.5, 0.0, 0.05), (0.7, 0.0, -0.3), (0.2, 0.0, 2.0)]


@pytest.mark.parametrize("target", UNREACHABLE)
def test_unreachable_targets_are_projected_and_never_tip_full_body(target):
    assert _hold_target(target, non_full_body=False).projected


def test_unreachable_high_target_is_projected_with_base_locked():
    assert _hold_target((0.2, 0.0, 2.0), non_full_body=True).projected


@pytest.mark.parametrize("target", [(1.5, 0.0, 0.05), (0.7, 0.0, -0.3)])
def test_unreachable_far_or_low_target_with_base_locked_never_tips(target):
    # the base's horizontal position is anchored (locked_xy_weight): a target the arm
    # cannot reach no longer drags the base over the front feet
    assert _hold_target(target, non_full_body=True).projected


def test_commands_are_clipped_or_rejected():
    model, data = _scene()
    ctl = B1Z1WholeBodyController(model).controller
    ctl.set_command(v_x=5.0, yaw_rate=-9.0, gripper=3.0)
    assert ctl.v_x == 0.6 and ctl.yaw_rate == -1.0 and ctl.gripper_closed
    with pytest.raises(ValueError, match="v_x must be finite"):
        ctl.set_command(v_x=float("nan"))
    with pytest.raises(ValueError, match=r"ee_delta must have shape \(6,\)"):
        ctl.set_command(ee_delta=np.zeros(3))
    with pytest.raises(ValueError, match=r"q must have shape \(26,\)"):
        ctl.compute(np.zeros(7), np.zeros(25))


def test_fresh_controllers_from_one_state_give_bit_identical_torques():
    """The same start and commands give the same numbers, run after run (seeds reproduce).

    ProxSuite's AVX-512 build solves one QP slightly differently from run to run;
    ``wbc_qp`` loads the baseline build (``wbc_qp.solvers._proxsuite``). With the AVX-512
    build most of these runs differ from the first in the last bits at the first walking
    tick (``benchmarks/results/proxsuite_builds.md``: 13 of 19).
    """
    from wbc_qp.solvers._proxsuite import DETERMINISTIC

    assert DETERMINISTIC
    model, data0 = _scene()
    runs = []
    for _ in range(10):
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = data0.qpos, data0.qvel
        mujoco.mj_forward(model, data)
        wbc = B1Z1WholeBodyController(model)
        wbc.controller.set_command(v_x=0.3, yaw_rate=0.2)
        taus = []
        for _ in range(20):
            taus.append(wbc.step(data).tau.copy())
            mujoco.mj_step(model, data)
        runs.append(np.array(taus))
    for taus in runs[1:]:
        assert np.array_equal(taus, runs[0])


def test_step_reads_and_writes_the_data_it_is_given():
    """The step keeps views of the last MjData's buffers: another MjData is read and
    written, not the first one's (the same torques as one MjData given the new state)."""
    model, data_a = _scene()
    data_b = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data_b, model.key("stand").id)
    data_b.qpos[2] -= 0.05  # another state: other torques
    data_b.qvel[:3] = 0.1
    one, other = B1Z1WholeBodyController(model), B1Z1WholeBodyController(model)
    _, same = _scene()  # ``other`` steps one MjData throughout, given b's state second
    one.step(data_a)
    other.step(same)
    ctrl_a = data_a.ctrl.copy()
    np.testing.assert_array_equal(same.ctrl, ctrl_a)
    one.step(data_b)
    same.qpos[:], same.qvel[:] = data_b.qpos, data_b.qvel
    other.step(same)
    np.testing.assert_array_equal(data_a.ctrl, ctrl_a)  # the first data untouched
    np.testing.assert_array_equal(data_b.ctrl, same.ctrl)
    assert not np.allclose(data_b.ctrl, ctrl_a)
