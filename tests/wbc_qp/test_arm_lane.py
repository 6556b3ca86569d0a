"""ArmController's one-kernel tick (the lane) against the same kernels called one by one.

Two controllers on the same arm, one with the lane and one without, are stepped in the
same MuJoCo loop; every change a caller can make between ticks is made to both. The
torques must agree to the bit (the lane runs the same kernels on the same arrays), and
the lane must really run: it is remade after each change that invalidates it.
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import arms
from robots.bridge import StateBridge
from wbc_qp import _compiled
from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.controllers import ArmController
from wbc_qp.model import RobotModel
from wbc_qp.solvers import DaqpSolver
from wbc_qp.tasks import PostureTask

pytestmark = pytest.mark.skipif(not _compiled.ENABLED, reason="the lane is compiled only")


class _Arm:
    """One controller on its own MuJoCo arm, counting the QP builds it needed."""

    def __init__(self, name: str, lane: bool, ee_ki: float) -> None:
        info = arms.arm_info(name)
        pin_model = arms.load_pinocchio(name)
        self.model = arms.load_mujoco(name)
        self.data = mujoco.MjData(self.model)
        self.bridge = StateBridge(pin_model, self.model)
        self.q0 = arms.ready_configuration(name)
        self.bridge.to_mujoco(self.q0, qpos=self.data.qpos, qvel=self.data.qvel)
        mujoco.mj_forward(self.model, self.data)
        self.robot = RobotModel(pin_model)
        self.ctl = ArmController(
            self.robot, info.ee_frame, self.q0, dt=self.model.opt.timestep, ee_ki=ee_ki
        )
        self.ctl._lane = lane
        self.robot.update(self.q0, np.zeros(self.robot.nv))
        self.start = self.robot.frame_placement(self.ctl.ee.frame_id).copy()
        self.builds = 0
        build = self.ctl.qp.build

        def counting(*args, **kwargs):
            self.builds += 1
            return build(*args, **kwargs)

        self.ctl.qp.build = counting

    def tick(self, i: int) -> np.ndarray:
        t = i * self.model.opt.timestep
        w = 2 * np.pi * 0.5
        p = self.start.translation + 0.04 * np.array([np.sin(w * t), np.cos(w * t) - 1, 0.0])
        dp = 0.04 * w * np.array([np.cos(w * t), -np.sin(w * t), 0.0])
        self.ctl.set_target(pin.SE3(self.start.rotation, p), np.r_[dp, 0, 0, 0])
        q, v = self.bridge.to_pinocchio(self.data.qpos, self.data.qvel)
        out = self.ctl.compute(q, v)
        tau = np.zeros(self.robot.nv)
        tau[self.robot.actuated_v] = out
        self.bridge.ctrl_from_tau(tau, self.data.ctrl)
        mujoco.mj_step(self.model, self.data)
        return out


def _run(name: str, ee_ki: float, changes: dict, ticks: int = 400) -> tuple[_Arm, _Arm]:
    fast, slow = _Arm(name, True, ee_ki), _Arm(name, False, ee_ki)
    for i in range(ticks):
        for arm in (fast, slow):
            if i in changes:
                changes[i](arm)
        a, b = fast.tick(i), slow.tick(i)
        np.testing.assert_array_equal(a, b, err_msg=f"tick {i}")
        assert fast.ctl.status == slow.ctl.status, i
        if fast.ctl.last is not None:
            np.testing.assert_array_equal(fast.ctl.last.tau, slow.ctl.last.tau)
            np.testing.assert_array_equal(fast.ctl.last.a, slow.ctl.last.a)
    return fast, slow


@pytest.mark.parametrize(("name", "ee_ki"), [("ur5", 0.0), ("z1", 5000.0), ("panda", 0.0)])
def test_lane_gives_the_kernels_answers_and_runs(name, ee_ki):
    fast, slow = _run(name, ee_ki, {})
    assert fast.ctl._arm_lane is not None
    assert slow.ctl._arm_lane is None
    assert fast.builds <= 3 < slow.builds  # the lane built every other tick's QP itself
    assert fast.ctl.fallbacks == slow.ctl.fallbacks == 0


def _new_pose_object(arm):  # set_target's checked path: new target arrays
    arm.ctl.ee.set_target(arm.ctl.ee.target)
    arm.ctl.ee.target_velocity = np.zeros(6)


def _new_posture(arm):
    arm.ctl.posture.set_target(arm.q0 + 0.05)


def _posture_off(arm):  # in place: only the kernel's enabled-task check sees it
    arm.ctl.posture.weight[:] = 0.0


def _posture_on(arm):
    arm.ctl.posture.weight[:] = 1e-3


def _new_gain(arm):
    arm.ctl.ee.kp = np.full(6, 600.0)


def _gain_in_place(arm):
    arm.ctl.ee.kd[:] = 45.0


def _new_frame(arm):  # a frame Jacobian asked for: the robot's batches grow
    arm.robot.frame_jacobian(1)
    arm.robot.frame_drift(2)


def _no_limits(arm):
    arm.ctl.qp.joint_limits = None


def _limits_back(arm):
    arm.ctl.qp.joint_limits = JointLimits(arm.robot, dt=arm.model.opt.timestep)


def _extra_task(arm):
    extra = PostureTask(arm.robot, 1e-4, kp=10.0, kd=5.0)
    extra.set_target(arm.q0)
    arm.ctl.qp.tasks.append(extra)


def _drop_extra_task(arm):
    arm.ctl.qp.tasks.pop()


def _new_solver(arm):
    arm.ctl.solver = DaqpSolver()


def _damping(arm):
    arm.robot.model.damping = np.full(arm.robot.nv, 0.5)


def _no_friction_feedforward(arm):
    arm.ctl.friction_feedforward = False


def _new_integral_gain(arm):
    arm.ctl.ee_ki = 0.0 if arm.ctl.ee_ki else 3000.0


@pytest.mark.parametrize(("name", "ee_ki"), [("ur5", 0.0), ("z1", 5000.0)])
def test_every_change_between_ticks_gives_the_same_torques(name, ee_ki):
    changes = {
        30: _new_pose_object,
        60: _new_posture,
        90: _posture_off,
        120: _posture_on,
        150: _new_gain,
        170: _gain_in_place,
        190: _new_frame,
        220: _no_limits,
        250: _limits_back,
        270: _extra_task,
        300: _drop_extra_task,
        320: _new_solver,
        340: _damping,
        360: _no_friction_feedforward,
        380: _new_integral_gain,
    }
    fast, slow = _run(name, ee_ki, changes, ticks=450)
    assert fast.ctl._arm_lane is not None  # remade after the last change
    # one build per tick only where a change made the lane wait for the structure
    assert fast.builds < 0.25 * slow.builds


def test_a_failed_qp_falls_back_the_same_way():
    def crossed(arm):  # torque bounds no QP can meet (lower above upper)
        arm.robot.tau_max[:] = -1.0

    fast, slow = _run("ur5", 0.0, {50: crossed}, ticks=80)
    assert fast.ctl.status == slow.ctl.status == "qp_failed"
    assert fast.ctl.fallbacks == slow.ctl.fallbacks == 30


def test_a_controller_refuses_to_be_copied_or_pickled():
    """A copy's kernels would write into the original's arrays (tables of addresses)."""
    import copy
    import pickle

    arm = _Arm("ur5", True, 0.0)
    for _ in range(5):
        arm.tick(_)
    for how in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="RobotModel cannot be copied"):
            how(arm.ctl if how is not copy.copy else arm.robot)


def test_the_lane_check_compares_every_source_it_was_made_with():
    """holds() compares sources() in line: each of them, replaced, ends the lane."""
    arm = _Arm("panda", True, 5000.0)
    for i in range(50):
        arm.tick(i)
    ctl, lane = arm.ctl, arm.ctl._arm_lane
    assert lane is not None and lane.holds(ctl)
    assert all(a is b for a, b in zip(lane.sources(ctl), lane.keys, strict=True))
    keys = lane.keys
    for i in range(len(keys)):
        lane.keys = keys[:i] + (object(),) + keys[i + 1 :]
        assert not lane.holds(ctl), i
    lane.keys = keys
    assert lane.holds(ctl)
