"""The fused inverse-dynamics build (one kernel per tick) against the part-by-part build."""

import dataclasses

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp import _compiled, _kernels
from wbc_qp.tasks.com_task import ComTask
from wbc_qp.tasks.frame_task import FrameTask
from wbc_qp.tasks.task import SE3_VIEWS

pytestmark = pytest.mark.skipif(not _compiled.AVAILABLE, reason="numba is not installed")


def _walking_controller(ticks: int):
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    wbc = B1Z1WholeBodyController(model)
    for i in range(ticks):
        moving = i * model.opt.timestep > 0.3
        wbc.controller.set_command(v_x=0.4 if moving else 0.0, yaw_rate=0.5 if moving else 0.0)
        wbc.step(data)
        mujoco.mj_step(model, data)
    return wbc.controller


def _arrays(p):
    return [np.array(getattr(p, f.name)) for f in dataclasses.fields(p) if f.name != "key"]


def _both_builds(qp, stance, relax=0, monkeypatch=None):
    """Build once fused, once part by part (the fused kernel refused), same state."""
    calls = []

    def counting_wrapper(kernel):
        def counting(*args):
            calls.append(1)
            return kernel(*args)

        return counting

    for name in ("id_assemble", "id_assemble_packed"):
        monkeypatch.setattr(_kernels, name, counting_wrapper(getattr(_kernels, name)))
    fused = _arrays(qp.build(stance, relax=relax))
    n_fused = len(calls)
    saved = {k: (ws.fused, ws.fused_tried) for k, ws in qp._workspaces.items()}
    for ws in qp._workspaces.values():
        ws.fused, ws.fused_tried = None, True
    try:
        parts = _arrays(qp.build(stance, relax=relax))
    finally:
        for k, (f, tried) in saved.items():
            qp._workspaces[k].fused, qp._workspaces[k].fused_tried = f, tried
    assert len(calls) == n_fused  # the second build did not use the kernel
    return fused, parts, n_fused


def _assert_same(a, b, tol=1e-12):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.isfinite(x), np.isfinite(y))
        finite = np.isfinite(y)
        np.testing.assert_allclose(x[finite], y[finite], rtol=0, atol=tol)


@pytest.mark.parametrize(("ticks", "relax"), [(100, 0), (100, 1), (400, 0), (400, 2)])
def test_fused_build_equals_the_part_by_part_build(ticks, relax, monkeypatch):
    """Standing (4 feet, support polygon) and trotting (2 feet, swing tasks), relaxed too."""
    ctl = _walking_controller(ticks)
    stance = ctl.gait.stance_legs()
    fused, parts, n_fused = _both_builds(ctl.qp, stance, relax, monkeypatch)
    assert n_fused == 1
    _assert_same(fused, parts)


def test_fused_build_takes_a_user_task_and_refuses_custom_force_references(monkeypatch):
    """A task the kernel does not know fills its own rows; custom force references: parts."""
    ctl = _walking_controller(120)
    robot, qp = ctl.robot, ctl.qp
    com = ComTask(robot, weight=3.0)
    com.set_target(robot.com() + np.array([0.01, -0.02, 0.0]))
    qp.tasks.append(com)
    stance = ctl.gait.stance_legs()
    robot.update(robot.q, robot.v)
    fused, parts, n_fused = _both_builds(qp, stance, 0, monkeypatch)
    assert n_fused == 1
    _assert_same(fused, parts)
    qp.force_task.references[stance[0]] = np.array([1.0, 2.0, 150.0])
    fused, parts, n_fused = _both_builds(qp, stance, 0, monkeypatch)
    assert n_fused == 0  # the custom reference sends the build down the part-by-part path
    _assert_same(fused, parts)


def test_a_frame_missing_from_the_batch_sends_the_build_down_the_parts_path(monkeypatch):
    ctl = _walking_controller(60)
    robot, qp = ctl.robot, ctl.qp
    hand = FrameTask(robot, robot.model.frames[robot.model.nframes - 1].name, 1.0, 0.5)
    hand.set_target(pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.6])))
    qp.tasks.append(hand)
    stance = ctl.gait.stance_legs()
    robot.update(robot.q, robot.v)
    fused, parts, n_fused = _both_builds(qp, stance, 0, monkeypatch)
    assert n_fused == 0  # its Jacobian was never asked for: not in this update's batch
    _assert_same(fused, parts)
    robot.update(robot.q, robot.v)  # now it is
    fused, parts, n_fused = _both_builds(qp, stance, 0, monkeypatch)
    assert n_fused == 1
    _assert_same(fused, parts)


def test_frame_task_target_views_follow_edits_and_replacements():
    ctl = _walking_controller(1)
    task = ctl.ee
    target = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.4, 0.1, 0.5]))
    task.set_target(target)
    p, R = task._target_flat()
    np.testing.assert_array_equal(p, task.target.translation)
    np.testing.assert_array_equal(R.reshape(3, 3, order="F"), task.target.rotation)
    task.set_target_position(np.array([0.7, -0.3, 0.2]))  # an in-place edit
    p, R = task._target_flat()
    np.testing.assert_array_equal(p, [0.7, -0.3, 0.2])
    task.target = pin.SE3.Identity()  # a new object
    p, R = task._target_flat()
    np.testing.assert_array_equal(p, np.zeros(3))
    np.testing.assert_array_equal(R, np.eye(3).ravel())
    if SE3_VIEWS:
        task.target.rotation = pin.exp3(np.array([0.0, 0.0, 0.5]))
        np.testing.assert_allclose(R.reshape(3, 3, order="F"), task.target.rotation)


def test_packed_arguments_give_the_same_build():
    """The kernel's unchanging arguments as one table of addresses: the same numbers."""
    from wbc_qp.formulations.inverse_dynamics import _Fused

    ctl = _walking_controller(400)
    stance = ctl.gait.stance_legs()
    packed = _arrays(ctl.qp.build(stance))
    fused = [ws.fused for ws in ctl.qp._workspaces.values() if ws.fused is not None]
    assert any(f.table is not None for f in fused)  # the walking build ran packed
    try:
        _Fused.packed = False
        for f in fused:
            f.static = None  # rebind: one by one
        unpacked = _arrays(ctl.qp.build(stance))
        assert all(f.table is None for f in fused if f.static is not None)
    finally:
        _Fused.packed = True
    _assert_same(packed, unpacked, tol=0.0)


def test_pack_refuses_what_the_kernel_would_misread():
    """Wrong dtype, order, dimensions or count: no table (the caller passes them one by one)."""
    a = np.zeros((3, 4))
    tab = _kernels.pack("dC d1 n", (a, np.zeros(5), 7))
    assert tab is not None and tab[0] == a.ctypes.data and list(tab[1:3]) == [3, 4]
    assert tab[8] == 7
    assert _kernels.pack("dF", (a,)) is None  # C order where F is expected
    assert _kernels.pack("dC", (a[:, ::2],)) is None  # not contiguous
    assert _kernels.pack("i1", (np.zeros(3),)) is None  # float where int64 is expected
    assert _kernels.pack("d1", (a,)) is None  # 2-D where 1-D is expected
    assert _kernels.pack("n", (1.5,)) is None
    assert _kernels.pack("d1 d1", (np.zeros(2),)) is None


def test_a_fixed_base_arm_with_one_task_frame_runs_the_fused_build(monkeypatch):
    """One frame (below the robot's default batch size): the fused kernel asks for batches."""
    from robots import arms
    from wbc_qp.controllers import ArmController
    from wbc_qp.model import RobotModel

    q0 = arms.ready_configuration("panda")
    robot = RobotModel(arms.load_pinocchio("panda"))
    ctl = ArmController(robot, arms.arm_info("panda").ee_frame, q0)
    robot.update(q0, np.zeros(robot.nv))
    start = robot.frame_placement(ctl.ee.frame_id)
    ctl.set_target(pin.SE3(start.rotation, start.translation + 0.03), np.full(6, 0.01))
    v = np.linspace(-0.2, 0.2, robot.nv)
    for _ in range(3):
        ctl.compute(q0, v)
    (ws,) = ctl.qp._workspaces.values()
    assert ws.fused is not None and ws.fused.table is not None
    robot.update(q0, v)
    fused, parts, n_fused = _both_builds(ctl.qp, None, 0, monkeypatch)
    assert n_fused == 1
    _assert_same(fused, parts)
