"""Bad input to the wbc_qp controllers: a named ConfigurationError, or a visible fallback.

Non-finite or improper targets, wrong-length or non-finite states, unknown frames (also
in a URDF that lacks them) and non-finite commands raise ``ConfigurationError`` naming
the argument; an infeasible QP returns finite torques with status ``"qp_failed"``.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import arms, b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController
from wbc_qp.controllers import ArmController, LeggedManipulatorController
from wbc_qp.exceptions import ConfigurationError, WbcError
from wbc_qp.model import RobotModel
from wbc_qp.tasks.frame_task import FrameTask

NAN, INF = float("nan"), float("inf")
ARM = "z1"

# A two-link arm whose URDF has no "tool0" frame.
URDF_WITHOUT_TOOL = """<?xml version="1.0"?>
<robot name="two_links">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
</robot>
"""


@functools.cache
def _arm_model() -> pin.Model:
    return arms.load_pinocchio(ARM)


@functools.cache
def _b1z1_mujoco() -> mujoco.MjModel:
    return b1z1.build_scene("plane", 0.0, None, seed=0).model


def _arm(**kw) -> tuple[ArmController, np.ndarray]:
    robot = RobotModel(_arm_model())
    q0 = arms.ready_configuration(ARM)
    return ArmController(robot, arms.arm_info(ARM).ee_frame, q0, **kw), q0


def _legged() -> tuple[LeggedManipulatorController, RobotModel, np.ndarray]:
    wbc = B1Z1WholeBodyController(_b1z1_mujoco())
    return wbc.controller, wbc.robot, b1z1.stand_configuration(wbc.robot.model)


def _start_pose(ctl: ArmController, q0: np.ndarray) -> pin.SE3:
    ctl.robot.update(q0, np.zeros(ctl.robot.nv))
    return ctl.robot.frame_placement(ctl.robot.frame_id(arms.arm_info(ARM).ee_frame)).copy()


# --------------------------------------------------------------------------- targets
@pytest.mark.parametrize("bad", [NAN, INF, -INF])
@pytest.mark.parametrize("where", ["translation", "rotation"])
def test_non_finite_target_pose_is_rejected_naming_the_pose(where, bad):
    ctl, q0 = _arm()
    pose = _start_pose(ctl, q0)
    if where == "translation":
        pose.translation = np.array([0.3, bad, 0.4])
    else:
        R = pose.rotation.copy()
        R[1, 2] = bad
        pose.rotation = R
    with pytest.raises(ConfigurationError, match="pose must have finite entries"):
        ctl.set_target(pose)


@pytest.mark.parametrize("rotation", [2.0 * np.eye(3), np.diag([1.0, 1.0, -1.0]), np.eye(3) + 1e-3])
def test_improper_target_rotation_is_rejected(rotation):
    ctl, q0 = _arm()
    pose = _start_pose(ctl, q0)
    pose.rotation = rotation
    with pytest.raises(ConfigurationError, match=r"pose.rotation must be a proper rotation"):
        ctl.set_target(pose)


def test_target_pose_must_be_an_se3():
    ctl, _ = _arm()
    with pytest.raises(ConfigurationError, match="pose must be a pinocchio.SE3; got ndarray"):
        ctl.set_target(np.eye(4))


@pytest.mark.parametrize("name", ["velocity", "acceleration"])
@pytest.mark.parametrize("bad", [NAN, INF])
def test_non_finite_target_twist_is_rejected_naming_the_argument(name, bad):
    ctl, q0 = _arm()
    twist = np.zeros(6)
    twist[4] = bad
    with pytest.raises(ConfigurationError, match=rf"{name} must be None or a finite array"):
        ctl.set_target(_start_pose(ctl, q0), **{name: twist})


@pytest.mark.parametrize("name", ["velocity", "acceleration"])
@pytest.mark.parametrize("value", [np.zeros(3), np.zeros((6, 1)), "fast"])
def test_target_twist_of_the_wrong_shape_is_rejected(name, value):
    ctl, q0 = _arm()
    with pytest.raises(ConfigurationError, match=rf"{name} must be None or a finite array"):
        ctl.set_target(_start_pose(ctl, q0), **{name: value})


def test_rejected_target_leaves_the_controller_unchanged():
    """A rejected call changes nothing: the next torques equal an untouched twin's."""
    ctl, q0 = _arm()
    twin, _ = _arm()
    pose = _start_pose(ctl, q0)
    pose.translation = pose.translation + np.array([0.05, 0.0, 0.02])
    for c in (ctl, twin):
        c.set_target(pose, np.r_[0.1, 0, 0, 0, 0, 0])
    other = pin.SE3(pose.rotation, pose.translation + 0.1)
    with pytest.raises(ConfigurationError, match="velocity"):
        ctl.set_target(other, np.r_[NAN, 0, 0, 0, 0, 0])
    with pytest.raises(ConfigurationError, match="acceleration"):
        ctl.set_target(other, np.zeros(6), np.r_[0, 0, INF, 0, 0, 0])
    v = np.zeros(ctl.robot.nv)
    assert np.array_equal(ctl.compute(q0, v), twin.compute(q0, v))


def test_unreachable_finite_target_is_valid_and_gives_finite_torques():
    ctl, q0 = _arm()
    ctl.set_target(pin.SE3(np.eye(3), np.array([5.0, 0.0, -3.0])))
    tau = ctl.compute(q0, np.zeros(ctl.robot.nv))
    assert ctl.status == "ok" and ctl.fallbacks == 0
    assert np.isfinite(tau).all()


# --------------------------------------------------------------------------- states
def _bad_states(nq: int, nv: int) -> list:
    q, v = np.zeros(nq), np.zeros(nv)
    q_nan, v_inf = q.copy(), v.copy()
    q_nan[-1], v_inf[0] = NAN, INF
    return [
        pytest.param(np.zeros(nq - 1), v, rf"q must have shape \({nq},\)", id="short q"),
        pytest.param(np.zeros(nq + 1), v, rf"q must have shape \({nq},\)", id="long q"),
        pytest.param(q, np.zeros(nv - 1), rf"v must have shape \({nv},\)", id="short v"),
        pytest.param(q, np.zeros((nv, 1)), rf"v must have shape \({nv},\)", id="2-D v"),
        pytest.param(q_nan, v, "q and v must be finite", id="NaN q"),
        pytest.param(q, v_inf, "q and v must be finite", id="inf v"),
    ]


@pytest.mark.parametrize(("q", "v", "message"), _bad_states(7, 7))
def test_arm_compute_rejects_wrong_length_or_non_finite_state(q, v, message):
    ctl, q0 = _arm(ee_ki=5000.0)  # with an integral term, a state to leave untouched
    twin, _ = _arm(ee_ki=5000.0)
    target = pin.SE3(_start_pose(ctl, q0).rotation, _start_pose(ctl, q0).translation + 0.01)
    for c in (ctl, twin):
        c.set_target(target)
        c.compute(q0, np.zeros(7))
    q = q + q0 if q.shape == q0.shape else q  # a valid q where only v is wrong
    with pytest.raises(ConfigurationError, match=message):
        ctl.compute(q, v)
    assert ctl.status == "ok" and ctl.fallbacks == 0
    assert np.array_equal(ctl.compute(q0, np.zeros(7)), twin.compute(q0, np.zeros(7)))


@pytest.mark.parametrize(("q", "v", "message"), _bad_states(26, 25))
def test_legged_compute_rejects_wrong_length_or_non_finite_state(q, v, message):
    ctl, _, q0 = _legged()
    q = q + q0 if q.shape == q0.shape else q
    with pytest.raises(ConfigurationError, match=message):
        ctl.compute(q, v)


# --------------------------------------------------------------------------- frames
def test_unknown_frame_is_named_by_robot_model_frame_task_and_controllers():
    robot = RobotModel(_arm_model())
    with pytest.raises(ConfigurationError, match="frame 'no_such_frame' is not in the model"):
        robot.frame_id("no_such_frame")
    with pytest.raises(ConfigurationError, match="frame 'no_such_frame' is not in the model"):
        FrameTask(robot, "no_such_frame")
    with pytest.raises(ConfigurationError, match="frame 'no_such_frame' is not in the model"):
        ArmController(robot, "no_such_frame", arms.ready_configuration(ARM))
    with pytest.raises(ConfigurationError, match="frame 'no_such_frame' is not in the model"):
        B1Z1WholeBodyController(_b1z1_mujoco(), ee_frame="no_such_frame")


def test_gripper_positions_of_the_wrong_length_are_rejected_naming_the_field():
    for name in ("gripper_open", "gripper_closed"):
        with pytest.raises(ConfigurationError, match=f"{name} must hold one position per gripper"):
            B1Z1WholeBodyController(_b1z1_mujoco(), **{name: (0.0, 0.1)})


def test_urdf_without_the_named_frame_is_rejected_naming_the_frame(tmp_path):
    path = tmp_path / "two_links.urdf"
    path.write_text(URDF_WITHOUT_TOOL)
    robot = RobotModel(path)
    assert robot.frame_id("link1") >= 0  # the URDF itself loads
    with pytest.raises(ConfigurationError, match="frame 'tool0' is not in the model"):
        ArmController(robot, "tool0", np.zeros(1))


# --------------------------------------------------------------------------- commands
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("v_x", NAN),
        ("v_x", INF),
        ("yaw_rate", NAN),
        ("yaw_rate", -INF),
        ("gripper", NAN),
        ("ee_delta", np.r_[0.0, 0.0, NAN, 0.0, 0.0, 0.0]),
        ("ee_delta", np.r_[0.0, 0.0, 0.0, INF, 0.0, 0.0]),
    ],
)
def test_non_finite_command_is_rejected_naming_the_field(field, value):
    ctl, robot, q0 = _legged()
    with pytest.raises(ConfigurationError, match=rf"{field} must be finite"):
        ctl.set_command(**{field: value})
    # nothing was taken in: still standing still, torques finite and solved
    assert ctl.v_x == 0.0 and ctl.yaw_rate == 0.0
    out = ctl.compute(q0, np.zeros(robot.nv))
    assert out.status == "ok" and np.isfinite(out.tau).all()


def test_non_finite_ee_target_is_rejected():
    ctl, _, _ = _legged()
    with pytest.raises(ConfigurationError, match="ee_target"):
        ctl.set_command(ee_target=pin.SE3(np.eye(3), np.array([NAN, 0.0, 0.7])))


def test_rejected_command_is_not_half_applied():
    ctl, _, _ = _legged()
    with pytest.raises(ConfigurationError, match="gripper must be finite"):
        ctl.set_command(v_x=0.3, gripper=NAN)
    assert ctl.v_x == 0.0
    with pytest.raises(ConfigurationError, match="ee_delta"):
        ctl.set_command(yaw_rate=0.5, ee_delta=np.zeros(5))
    assert ctl.yaw_rate == 0.0


# --------------------------------------------------------------------------- infeasible QP
def test_infeasible_arm_qp_falls_back_visibly_with_finite_torques():
    ctl, q0 = _arm()
    robot = ctl.robot
    idx = robot.actuated_v
    # the shoulder at its upper limit moving outward at 20 rad/s: stopping inside the
    # limit's look-ahead needs more torque than the joint has, so the QP is infeasible
    q, v = q0.copy(), np.zeros(robot.nv)
    q[1], v[1] = robot.q_upper[1], 20.0
    assert ctl.compute(q0, np.zeros(robot.nv)) is not None and ctl.status == "ok"
    tau = ctl.compute(q, v)
    assert ctl.status == "qp_failed" and ctl.fallbacks == 1 and ctl.last is None
    assert tau.shape == (robot.na,) and np.isfinite(tau).all()
    assert (np.abs(tau) <= robot.tau_max[idx]).all()
    # the fallback opposes the motion (damping) on the runaway joint
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)[idx]
    assert tau[1] < gravity[1]
    # back to a sane state: solved again, the counter keeps the one fallback
    ctl.compute(q0, np.zeros(robot.nv))
    assert ctl.status == "ok" and ctl.fallbacks == 1 and ctl.last is not None


def test_infeasible_legged_qp_returns_qp_failed_with_finite_safe_torques():
    ctl, robot, q0 = _legged()
    v = np.zeros(robot.nv)
    v[3:6] = 60.0  # a base spinning at 60 rad/s: no contact forces can hold the feet
    out = ctl.compute(q0, v)
    assert out.status == "qp_failed"
    assert out.relaxed == ctl.cfg.max_relax  # every relaxation was tried first
    idx = robot.actuated_v
    assert out.tau.shape == (robot.na,) and np.isfinite(out.tau).all()
    assert (np.abs(out.tau) <= robot.tau_max[idx]).all()
    assert np.array_equal(out.tau, ctl.safe_torques())
    assert ctl.compute(q0, np.zeros(robot.nv)).status == "ok"


def test_every_error_is_a_wbc_error_and_a_value_error():
    ctl, q0 = _arm()
    with pytest.raises(WbcError):
        ctl.compute(q0[:-1], np.zeros(7))
    with pytest.raises(ValueError):
        ctl.set_target(_start_pose(ctl, q0), np.full(6, NAN))


def test_arm_controller_solver_is_checked_and_both_solvers_agree():
    with pytest.raises(ConfigurationError, match="solver must be 'daqp' or 'proxqp'; got 'osqp'"):
        _arm(solver="osqp")
    taus = []
    for solver in ("daqp", "proxqp"):
        ctl, q0 = _arm(solver=solver)
        target = _start_pose(ctl, q0)
        target.translation[2] += 0.05
        ctl.set_target(target)
        taus.append(ctl.compute(q0, np.zeros(len(q0))))
        assert ctl.status == "ok"
    np.testing.assert_allclose(taus[0], taus[1], atol=1e-4)
