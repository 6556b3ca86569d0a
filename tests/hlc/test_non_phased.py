"""The non-phased low level (leg joint PD + arm IK): command, actions, tracking, env.

Tolerances were measured on the seeded scene below (plane, 0.3 m table, cuboidal object,
seed 5) and leave a margin; the measured values are in the comments.
"""

from __future__ import annotations

import dataclasses
import math
import time

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hlc.lowlevel import LOWLEVELS, make_lowlevel
from hlc.lowlevel.non_phased import (
    EE_ACTION_SCALE,
    LEG_ACTION_SCALE,
    NonPhasedCommand,
    NonPhasedLowLevel,
    leg_limits,
    leg_stand,
)
from robots.b1z1 import constants as c


@pytest.fixture(scope="module")
def backend():
    """The backend with its scene built and bound."""
    ll = make_lowlevel("non_phased")
    scene = ll.build_scene("plane", 0.3, "cuboidal", 5)
    ll.bind(scene)
    return ll, scene


def _new_data(scene, ll, pose=(0.0, 0.0, 0.0)):
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.model.key(c.STAND_KEY).id)
    ll.reset(data, pose)
    return data


def _run(ll, data, command, seconds):
    status = None
    for _ in range(round(seconds / 0.1)):
        status = ll.step(data, command, 0.1)
        assert status.ok, status
    return status


def _ee_in_heading(ll, data) -> pin.SE3:
    """The EE pose in the heading frame of the measured base (where deltas act)."""
    p, R = ll.ee_pose(data)
    pos, quat = ll.base_pose(data)
    yaw = 2.0 * math.atan2(quat[3], quat[0])  # small roll and pitch
    heading = pin.SE3(pin.exp3(np.array([0.0, 0.0, yaw])), np.array([pos[0], pos[1], 0.0]))
    return heading.actInv(pin.SE3(R, p))


# ---------------------------------------------------------------------- registry, command
def test_registered_and_built_by_name():
    assert LOWLEVELS["non_phased"] is NonPhasedLowLevel
    ll = make_lowlevel("non_phased")
    assert isinstance(ll, NonPhasedLowLevel)
    assert ll.action_dim == 19 and ll.physics_dt == 0.002
    with pytest.raises(ValueError, match="ik_dt must be a multiple"):
        NonPhasedLowLevel(ik_dt=0.003)
    with pytest.raises(ValueError, match="kp_leg must be finite and > 0"):
        NonPhasedLowLevel(kp_leg=0.0)


@pytest.mark.parametrize("field", ["leg_targets", "ee_delta", "gripper"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_command_names_the_field(field, bad):
    kwargs = {"leg_targets": leg_stand().copy(), "ee_delta": np.zeros(6), "gripper": 0.0}
    if field == "gripper":
        kwargs[field] = bad
    else:
        kwargs[field] = kwargs[field].copy()
        kwargs[field][2] = bad
    with pytest.raises(ValueError, match=f"^{field} must be finite"):
        NonPhasedCommand(**kwargs)


def test_command_shapes_and_clipping():
    with pytest.raises(ValueError, match=r"leg_targets must have shape \(12,\)"):
        NonPhasedCommand(np.zeros(11))
    with pytest.raises(ValueError, match=r"ee_delta must have shape \(6,\)"):
        NonPhasedCommand(ee_delta=np.zeros(7))
    lo, hi = leg_limits()
    cmd = NonPhasedCommand(np.full(12, 10.0), gripper=3.0)
    assert cmd.leg_targets == pytest.approx(hi) and cmd.gripper == 1.0 and cmd.close_gripper
    assert NonPhasedCommand(np.full(12, -10.0)).leg_targets == pytest.approx(lo)
    default = NonPhasedCommand()
    assert default.leg_targets == pytest.approx(leg_stand()) and not default.close_gripper
    assert default.as_array().shape == (19,)
    with pytest.raises(ValueError):
        default.leg_targets[0] = 1.0  # read-only


def test_command_from_action_scales_and_clips(backend):
    ll, _ = backend
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.0, 1.0, 19)
    cmd = ll.command_from_action(a)
    assert cmd.leg_targets == pytest.approx(leg_stand() + LEG_ACTION_SCALE * a[:12])
    assert cmd.ee_delta == pytest.approx(a[12:18] * EE_ACTION_SCALE)
    assert cmd.gripper == float(a[18] > 0)
    big = ll.command_from_action(np.full(19, 5.0))  # clipped to [-1, 1] first
    assert big.leg_targets == pytest.approx(leg_stand() + LEG_ACTION_SCALE)
    assert big.ee_delta == pytest.approx(EE_ACTION_SCALE) and big.close_gripper
    assert ll.command_from_action(np.zeros(19)).gripper == 0.0  # 0 keeps it open
    hold = ll.hold_command(big)
    assert hold.ee_delta.tolist() == [0.0] * 6
    assert hold.leg_targets == pytest.approx(big.leg_targets) and hold.gripper == 1.0
    with pytest.raises(ValueError, match=r"action must have shape \(19,\)"):
        ll.command_from_action(np.zeros(9))
    bad = np.zeros(19)
    bad[3] = math.nan
    with pytest.raises(ValueError, match="^leg_targets must be finite"):
        ll.command_from_action(bad)


# ---------------------------------------------------------------------- physics
def test_bind_checks_its_scene(backend):
    ll, scene = backend
    with pytest.raises(ValueError, match="needs a scene from its build_scene"):
        NonPhasedLowLevel().bind(dataclasses.replace(scene, extras={}))
    m = scene.model
    a = m.actuator(c.LEG_JOINTS[2]).id
    assert m.actuator_gainprm[a, 0] == ll.gains["kp_leg"]
    assert m.actuator_forcerange[a, 1] == pytest.approx(140.0)  # the motor's torque limit


def test_smoke_reset_and_step(backend):
    ll, scene = backend
    data = _new_data(scene, ll, (0.2, 0.1, 0.5))
    pos, quat = ll.base_pose(data)
    assert pos == pytest.approx([0.2, 0.1, c.STAND_BASE_HEIGHT], abs=1e-9)
    assert quat == pytest.approx([math.cos(0.25), 0, 0, math.sin(0.25)], abs=1e-9)
    feet = [data.site_xpos[scene.model.site(f).id][2] for f in c.FOOT_FRAMES]
    assert feet == pytest.approx([c.FOOT_RADIUS] * 4, abs=0.002)
    assert ll.gripper_opening(data) == pytest.approx(1.0)
    p, R = ll.ee_pose(data)
    t_p, t_R = ll.ee_target()
    assert p == pytest.approx(t_p, abs=1e-9) and R == pytest.approx(t_R, abs=1e-9)
    rng = np.random.default_rng(1)
    status = ll.step(data, ll.command_from_action(rng.uniform(-0.2, 0.2, 19)), 0.1)
    assert status.ok and status.status == "ok" and status.info["ik_failures"] == 0
    assert status.info["body_contact"] is False
    q, v = ll.joint_state(data)
    lin, ang = ll.base_velocity(data)
    pos, quat = ll.base_pose(data)
    ee_p, ee_R = ll.ee_pose(data)
    t_p, t_R = ll.ee_target()
    out = (q, v, pos, quat, lin, ang, ee_p, ee_R, t_p, t_R, ll.grasp_point(data))
    shapes = [x.shape for x in out]
    assert shapes == [(19,), (19,), (3,), (4,), (3,), (3,), (3,), (3, 3), (3,), (3, 3), (3,)]
    for x in (*out, data.qpos, data.qvel, data.ctrl):
        assert np.isfinite(x).all()
    assert not ll.fallen(data)
    with pytest.raises(TypeError, match="command must be a NonPhasedCommand"):
        ll.step(data, object(), 0.1)
    with pytest.raises(ValueError, match="duration must be finite"):
        ll.step(data, NonPhasedCommand(), math.nan)


def test_zero_action_stands(backend):
    # measured: the base sags 4.5 cm under the pure PD (0.4825 m at 2 s) and rocks back
    # 6 cm while it sags: 6.7 cm moved in the first second, 9 mm in the second, 3 mm in
    # the third, < 1 mm/s after; yaw 5e-4 rad; EE 0.6 mm off its target. Cost 3.1-3.5
    # ms per 0.1 s step on this shared 2-core machine (~1.9 ms of it MuJoCo physics)
    ll, scene = backend
    data = _new_data(scene, ll)
    zero = ll.command_from_action(np.zeros(19))
    _run(ll, data, zero, 1.0)
    p1, _ = ll.base_pose(data)
    t0 = time.perf_counter()
    _run(ll, data, zero, 1.0)
    ms = (time.perf_counter() - t0) * 1e3 / 10
    p2, quat = ll.base_pose(data)
    assert not ll.fallen(data)
    assert abs(p2[2] - c.STAND_BASE_HEIGHT) < 0.06
    assert np.linalg.norm(p2 - p1) < 0.02
    assert abs(2.0 * math.atan2(quat[3], quat[0])) < 0.02  # heading kept
    ee, _ = ll.ee_pose(data)
    assert np.linalg.norm(ee - ll.ee_target()[0]) < 0.004  # measured 0.7 mm
    assert ms < 50.0  # a loose guard; see the comment for the measured cost


def test_ee_delta_moves_the_ee_by_the_delta(backend):
    # measured (heading frame) 0.1 / 0.2 / 0.3 / 0.4 s after the delta's step:
    # 1.6 / 1.9 / 2.4 / 3.4 mm and 1.0 / 0.2 / 1.8 / 5.3 mrad (the base still rocks)
    ll, scene = backend
    data = _new_data(scene, ll)
    zero = NonPhasedCommand()
    _run(ll, data, zero, 1.0)
    e0 = _ee_in_heading(ll, data)
    delta = np.array([0.02, 0.0, 0.02, 0.0, 0.0, 0.06])
    ll.step(data, NonPhasedCommand(ee_delta=delta), 0.1)
    _run(ll, data, zero, 0.4)
    e1 = _ee_in_heading(ll, data)
    moved = e1.translation - e0.translation
    assert np.linalg.norm(moved - delta[:3]) < 0.008
    turned = pin.log3(e1.rotation @ e0.rotation.T)
    assert np.linalg.norm(turned - delta[3:]) < 0.015


def test_leg_targets_are_tracked(backend):
    # measured after 0.3 s: max |q - target| 0.18 rad (the stance legs' sag under
    # gravity, kp 300), the commanded change realized within 0.047 rad
    ll, scene = backend
    data = _new_data(scene, ll)
    _run(ll, data, NonPhasedCommand(), 0.5)
    q0, _ = ll.joint_state(data)
    offset = np.tile([0.1, 0.1, -0.1], 4)
    _run(ll, data, NonPhasedCommand(leg_stand() + offset), 0.3)
    q1, _ = ll.joint_state(data)
    assert np.abs(q1[:12] - (leg_stand() + offset)).max() < 0.25
    assert np.abs((q1[:12] - q0[:12]) - offset).max() < 0.08
    assert not ll.fallen(data)


def test_gripper_closes_and_opens(backend):
    ll, scene = backend
    data = _new_data(scene, ll)
    _run(ll, data, NonPhasedCommand(gripper=1.0), 0.6)  # 1.2 rad at 3 rad/s: 0.4 s
    assert ll.gripper_opening(data) < 0.05
    _run(ll, data, NonPhasedCommand(gripper=0.0), 0.6)
    assert ll.gripper_opening(data) > 0.95


def test_deterministic_across_resets(backend):
    ll, scene = backend
    rng = np.random.default_rng(2)
    actions = rng.uniform(-0.5, 0.5, (3, 19))
    runs = []
    for _ in range(2):
        data = _new_data(scene, ll, (0.1, 0.0, -0.3))
        for a in actions:
            ll.step(data, ll.command_from_action(a), 0.1)
        runs.append((data.qpos.copy(), data.qvel.copy(), ll.ee_target()[0]))
    for x, y in zip(*runs, strict=True):
        assert np.array_equal(x, y)


# ---------------------------------------------------------------------- env
def test_inside_the_env():
    import torch

    from hlc.env import EnvConfig, LocoManipEnv

    cfg = EnvConfig(
        num_envs=1,
        workers=1,
        pool_size=1,
        backend="non_phased",
        terrains=("plane",),
        categories=("cuboidal",),
        seed=0,
    )
    env = LocoManipEnv(cfg, perception=False)
    assert env.num_actions == 19
    obs, rew, done, _ = env.step(torch.zeros(1, 19))
    assert torch.isfinite(rew).all()
    for v in obs.values():
        assert torch.isfinite(v).all()
    with pytest.raises(ValueError, match="actions must have shape"):
        env.step(torch.zeros(1, 9))
