"""The walking controller's one-kernel QP tick (its lanes) against the separate kernels.

Two B1 + Z1 controllers, one with the lanes and one without, walk side by side in two
MuJoCo scenes (with the lanes, a tick whose stance did not change runs the locomotion
kernel and the lane as one call, ``LeggedLane.run_walking``); every change a caller can
make between ticks is made to both. The torques must agree to the bit (a lane runs the
same kernels on the same arrays), and the lanes must really run: they are remade after
each change that invalidates them.
"""

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp import _compiled
from wbc_qp.controllers._legged_lane import LeggedLane
from wbc_qp.solvers import DaqpSolver

pytestmark = pytest.mark.skipif(not _compiled.ENABLED, reason="the lanes are compiled only")


class _Robot:
    def __init__(self, lane: bool) -> None:
        self.model = b1z1.build_scene("plane", 0.0, None, seed=0).model
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("stand").id)
        mujoco.mj_forward(self.model, self.data)
        self.wbc = B1Z1WholeBodyController(self.model)
        self.ctl = self.wbc.controller
        self.ctl._lane = lane

    def tick(self, i: int):
        t = i * self.model.opt.timestep
        moving = 0.3 < t < 1.6
        self.ctl.set_command(v_x=0.4 if moving else 0.0, yaw_rate=0.4 if moving else 0.0)
        if i == 0:
            self.ctl.set_command(ee_target=pin.SE3(np.eye(3), np.array([0.65, 0.05, 0.55])))
        out = self.wbc.step(self.data)
        mujoco.mj_step(self.model, self.data)
        return out


def _run(changes: dict, ticks: int, fused: list | None = None) -> tuple[_Robot, _Robot, int]:
    """Walk both; return them and the ticks a lane ran (alone, or fused: ``fused[0]``)."""
    fast, slow = _Robot(True), _Robot(False)
    runs = [0]
    fused = [0] if fused is None else fused
    run, run_walking = LeggedLane.run, LeggedLane.run_walking

    def counting(self, ctl, _run=run):
        runs[0] += 1
        return _run(self, ctl)

    def counting_walking(self, ctl, w, per_tick, t_fb, _run=run_walking):
        flags, out = _run(self, ctl, w, per_tick, t_fb)
        if out is not None:  # (else the tick goes on as after the locomotion kernel)
            runs[0] += 1
            fused[0] += 1
        return flags, out

    LeggedLane.run, LeggedLane.run_walking = counting, counting_walking
    try:
        for i in range(ticks):
            for robot in (fast, slow):
                if i in changes:
                    changes[i](robot)
            a, b = fast.tick(i), slow.tick(i)
            np.testing.assert_array_equal(a.tau, b.tau, err_msg=f"tick {i}")
            assert (a.status, a.stance, a.relaxed) == (b.status, b.stance, b.relaxed), i
    finally:
        LeggedLane.run, LeggedLane.run_walking = run, run_walking
    assert fast.data.qpos[2] > 0.3 and slow.data.qpos[2] > 0.3  # still up
    return fast, slow, runs[0]


def test_lanes_give_the_kernels_answers_while_walking_and_standing():
    fused = [0]
    fast, slow, runs = _run({}, 1000, fused)
    assert slow.ctl._lanes == {}
    assert len(fast.ctl._lanes) >= 2  # a trot's two stances (and standing's)
    assert runs > 0.9 * 1000
    # most ticks run the locomotion kernel and the lane as one call (all but the
    # contact changes and the first tick of each lane)
    assert fused[0] > 0.8 * 1000


def _new_gain(r):
    r.ctl.ee.kp = np.full(6, 700.0)


def _weight_in_place(r):  # in place: only the kernel's enabled-task check sees it
    r._weight = r.ctl.posture.weight.copy()
    r.ctl.posture.weight[:] = 0.0


def _weight_back(r):
    r.ctl.posture.weight[:] = r._weight


def _new_posture(r):
    r.ctl.posture.set_target(r.ctl.posture.target.copy())


def _normal(r):  # new friction pyramids
    for c in r.ctl.qp.contacts.values():
        c.set_normal(np.array([0.0, 0.02, 1.0]))


def _force_weight(r):
    r.ctl.force_task.set_weight(2 * r.ctl.force_task.weight)


def _force_reference(r):  # a custom force reference: the lanes stand aside
    r.ctl.force_task.references["FL"] = np.array([0.0, 0.0, 150.0])


def _no_force_reference(r):
    r.ctl.force_task.references.clear()


def _new_frame(r):  # a frame Jacobian asked for: the robot's batches grow
    r.ctl.robot.frame_jacobian(3)
    r.ctl.robot.frame_drift(4)


def _no_limits(r):
    r._limits = r.ctl.qp.joint_limits
    r.ctl.qp.joint_limits = None


def _limits_back(r):
    r.ctl.qp.joint_limits = r._limits


def _new_solver(r):
    r.ctl.solver = DaqpSolver()


def _pitch(r):  # the base bounds' limits (rebuilt arrays)
    r.ctl.bounds.pitch = (-0.3, 0.3)


def test_every_change_between_ticks_gives_the_same_torques():
    changes = {
        100: _new_gain,
        160: _weight_in_place,
        200: _weight_back,
        260: _new_posture,
        320: _normal,
        380: _force_weight,
        440: _force_reference,
        480: _no_force_reference,
        540: _new_frame,
        600: _no_limits,
        650: _limits_back,
        700: _new_solver,
        760: _pitch,
    }
    fast, slow, runs = _run(changes, 900)
    assert fast.ctl._lanes
    assert runs > 0.6 * 900  # the lanes were remade after each change


def test_a_disabled_tasks_new_weight_array_sends_the_tick_to_the_separate_kernels():
    """A disabled task's ``set_weight`` (a new array) is not in the gathered parameters,
    but the enabled-task check's table points to its old weight: the lane must see it."""

    def new_weights(r):
        for task in r.ctl.qp.tasks:
            task.set_weight(task.weight.copy())

    fast, slow, runs = _run({150: new_weights, 400: new_weights}, 500)
    assert fast.ctl._lanes and runs > 0.8 * 500


def test_the_lane_check_compares_every_source_it_was_made_with():
    """holds() compares sources() in line: each of them, replaced, ends the lane."""
    robot = _Robot(True)
    for i in range(300):
        robot.tick(i)
    ctl = robot.ctl
    lane = ctl._lanes[ctl._walk["stance"]]
    assert all(a is b for a, b in zip(lane.sources(ctl), lane.keys, strict=True))
    keys = lane.keys
    assert lane.holds(ctl)
    for i in range(len(keys)):
        lane.keys = keys[:i] + (object(),) + keys[i + 1 :]
        assert not lane.holds(ctl), i
    lane.keys = keys
    assert lane.holds(ctl)


_STANDING_ONLY = """
import mujoco
from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp import _kernels
model = b1z1.build_scene("plane", 0.0, None, seed=0).model
data = mujoco.MjData(model)
mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
mujoco.mj_forward(model, data)
wbc = B1Z1WholeBodyController(model)
for _ in range(20):  # standing: one stance, its lane made, never a contact change
    wbc.step(data)
    mujoco.mj_step(model, data)
assert wbc.controller._lanes, "no lane was made"
print(len(_kernels.legged_tick.signatures))
"""


def test_a_lane_loads_the_contact_change_kernel_when_it_is_made():
    """In a fresh process: standing never runs LeggedLane.run, yet its kernel is loaded
    (at the lane's construction, not at the walk's first contact change)."""
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", _STANDING_ONLY], capture_output=True, text=True, cwd=root
    )
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.split()[-1]) >= 1
