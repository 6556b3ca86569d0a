"""The Z1 gripper primitives hold a cube and a cylinder through a lift.

A fixed-base Z1 (``robots.arms.grasp_scene``) grasps an object top-down from a pedestal:
Pinocchio damped-least-squares IK turns a straight-line ``gripperStator`` path into joint
targets, a PD with gravity compensation tracks them (torques clipped at the motors'
ctrlrange), and the gripper closes under a torque-capped PD (``SQUEEZE_TORQUE``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import arms
from robots.arms import grasp_scene as gs
from robots.b1z1 import gripper as gp
from robots.bridge import StateBridge

STATOR = "gripperStator"
#: Stator orientation of a top-down grasp: fingers (x) down, jaws closing along world x.
R_DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
KP = np.array([1000.0, 1500.0, 1000.0, 300.0, 100.0, 40.0])  # [N m/rad]
KD = np.array([20.0, 30.0, 20.0, 4.0, 1.5, 0.1])  # [N m s/rad], explicit: kd dt / M < 0.3
GRIPPER_KP, GRIPPER_KD = 20.0, 0.05
GRIPPER_OPEN = -1.0  # [rad]: 7.8 cm between the pads at the palm
CLOSING_SPEED = 3.0  # [rad/s] of the gripper target
APPROACH_CLEARANCE = 0.008  # [m] between the lower pad and the object while descending
LIFT = 0.10  # [m]
# Phase times in [s]: settle, descend 8 cm, close, squeeze, lift over 1.5 s, hold.
T_DESCEND, T_CLOSE, T_LIFT, T_LIFTED, T_END = 0.2, 1.4, 2.2, 3.7, 5.2
HOLD_WINDOW = 3.0  # [s] of lift + hold over which the object must not move in the hand


def solve_ik(model, data, frame_id, target: pin.SE3, q0, iters=20, damping=1e-4, tol=1e-9):
    """Damped-least-squares IK of the arm joints (the gripper joint is left as is)."""
    q = q0.copy()
    for _ in range(iters):
        pin.framesForwardKinematics(model, data, q)
        error_se3 = data.oMf[frame_id].actInv(target)
        err = pin.log6(error_se3).vector
        if err @ err < tol:
            break
        jac = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
        jac = -pin.Jlog6(error_se3.inverse()) @ jac
        jac[:, 6:] = 0.0
        dq = -jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), err)
        q = np.clip(pin.integrate(model, q, dq), model.lowerPositionLimit, model.upperPositionLimit)
    return q


def min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class GraspResult:
    slip: float  # [m] max change of the object position in the stator frame over the window
    rise: float  # [m] object height gain, end minus start
    gripper_q: float  # [rad] jaw angle at the end
    in_hand: np.ndarray  # object position in the stator frame at the end [m]


def grasp_and_lift(obj: gs.GraspObject, offset_xy=(0.0, 0.0), yaw=0.0) -> GraspResult:
    """Grasp ``obj`` (placed off its nominal pose by ``offset_xy``, ``yaw``) and lift it."""
    pedestal = gs.PedestalSpec()
    spec = gs.z1_grasp_spec(obj, pedestal, object_offset_xy=offset_xy, object_yaw=yaw)
    model = spec.compile()
    data = mujoco.MjData(model)
    pin_model = arms.load_pinocchio("z1")
    pin_data = pin_model.createData()
    bridge = StateBridge(pin_model, model)
    frame = pin_model.getFrameId(STATOR, pin.FrameType.BODY)
    # Grasp as deep as the pedestal allows (jaw tips 4 mm above it), object resting
    # APPROACH_CLEARANCE off the lower pad; the planner sees the nominal object pose.
    h, w = obj.full_height, obj.size
    depth = max(gp.TIP_X + 0.004 - h / 2, gp.PALM_FRONT_X + 0.003 + h / 2)
    in_hand = np.array([depth, 0.0, gp.LOWER_PAD_Z + w / 2 + APPROACH_CLEARANCE])
    grasp = np.r_[pedestal.top[:2], pedestal.height + h / 2] - R_DOWN @ in_hand

    def stator_target(t: float) -> pin.SE3:
        dz = 0.08 * (1.0 - min_jerk((t - T_DESCEND) / (T_CLOSE - T_DESCEND - 0.2)))
        dz += LIFT * min_jerk((t - T_LIFT) / (T_LIFTED - T_LIFT))
        return pin.SE3(R_DOWN, grasp + np.array([0.0, 0.0, dz]))

    q_des = arms.ready_configuration("z1")
    q_des[6] = GRIPPER_OPEN
    q_des = solve_ik(pin_model, pin_data, frame, stator_target(0.0), q_des, iters=300)
    bridge.to_mujoco(q_des, qpos=data.qpos, qvel=data.qvel)
    mujoco.mj_forward(model, data)
    lo, hi = model.actuator_ctrlrange.T
    site, body = model.site(gs.STATOR_SITE).id, model.body(gs.OBJECT).id
    dt = model.opt.timestep
    rel, height = [], []
    for k in range(round(T_END / dt)):
        t = k * dt
        if k % 5 == 0:  # 100 Hz targets
            q_des = solve_ik(pin_model, pin_data, frame, stator_target(t), q_des)
        q, v = bridge.to_pinocchio(data.qpos, data.qvel)
        tau = pin.computeGeneralizedGravity(pin_model, pin_data, q)
        tau[:6] += KP * (q_des[:6] - q[:6]) - KD * v[:6]
        jaw_target = min(0.0, GRIPPER_OPEN + CLOSING_SPEED * max(0.0, t - T_CLOSE))
        jaw = tau[6] + GRIPPER_KP * (jaw_target - q[6]) - GRIPPER_KD * v[6]
        tau[6] = np.clip(jaw, -gp.SQUEEZE_TORQUE, gp.SQUEEZE_TORQUE)
        data.ctrl[:] = np.clip(bridge.ctrl_from_tau(tau), lo, hi)
        mujoco.mj_step(model, data)
        rot = data.site_xmat[site].reshape(3, 3)
        rel.append(rot.T @ (data.xpos[body] - data.site_xpos[site]))
        height.append(data.xpos[body][2])
    rel = np.array(rel)
    i0 = round(T_LIFT / dt)
    window = rel[i0 : i0 + round(HOLD_WINDOW / dt)]
    slip = float(np.linalg.norm(window - window[0], axis=1).max())
    return GraspResult(slip, height[-1] - height[0], float(data.qpos[6]), rel[-1])


def test_jaw_helpers_match_the_mujoco_geometry():
    params = gp.GripperParams()
    assert gp.jaw_gap(0.0) == pytest.approx(0.0, abs=1e-12)
    assert gp.jaw_gap(gp.parallel_angle()) == pytest.approx(params.parallel_gap, abs=1e-9)
    model = gs.z1_grasp_spec(gs.GraspObject()).compile()
    data = mujoco.MjData(model)
    upper, lower = model.geom("gripper_upper_jaw").id, model.geom("gripper_lower_jaw").id
    for width in (0.02, 0.03, 0.04, 0.05, 0.06):
        q = gp.closing_angle(width)
        assert gp.jaw_gap(q) == pytest.approx(width, abs=1e-9)
        data.qpos[6] = q
        mujoco.mj_forward(model, data)
        fromto = np.zeros(6)
        dist = mujoco.mj_geomDistance(model, data, upper, lower, 0.2, fromto)
        assert dist == pytest.approx(width, abs=1e-6)
    # at parallel_angle the upper pad's face normal is the lower pad's
    data.qpos[6] = gp.parallel_angle()
    mujoco.mj_forward(model, data)
    z_upper = data.geom_xmat[upper].reshape(3, 3)[:, 2]
    z_lower = data.geom_xmat[lower].reshape(3, 3)[:, 2]
    assert z_upper @ z_lower == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(ValueError, match=r"parallel_gap must be in \[0.02, 0.08\]"):
        gp.GripperParams(parallel_gap=0.1)


CASES = {
    "cube": gs.GraspObject("box", 0.05, mass=0.15, friction=0.9),
    "cylinder": gs.GraspObject("cylinder", 0.05, height=0.07, mass=0.15, friction=0.9),
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", sorted(CASES))
def test_grasp_lift_and_hold(name, seed):
    obj = CASES[name]
    offset, yaw = np.zeros(2), 0.0
    if seed:  # misplaced by up to 5 mm and 0.1 rad; mass and friction within spec
        rng = np.random.default_rng(seed)
        offset, yaw = rng.uniform(-0.005, 0.005, 2), rng.uniform(-0.1, 0.1)
        obj = gs.GraspObject(
            obj.shape, obj.size, obj.height, rng.uniform(0.1, 0.2), rng.uniform(0.8, 1.0)
        )
    result = grasp_and_lift(obj, offset, yaw)
    # the object went up with the hand (an arm that never grasps leaves it at rise 0)
    assert result.rise == pytest.approx(LIFT, abs=0.01)
    # ... and did not move in the hand over 3 s of lift and hold
    assert result.slip < 0.005
    # ... held flat on the lower pad, the jaw stopped by the object, not closed
    assert result.in_hand[2] == pytest.approx(gp.LOWER_PAD_Z + obj.size / 2, abs=0.003)
    assert result.gripper_q == pytest.approx(gp.closing_angle(obj.size), abs=0.05)
