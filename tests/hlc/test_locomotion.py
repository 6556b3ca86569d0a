"""The learned low level: gait clock, observation layout, expert, DAgger, the rl backend."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
import torch

from hlc.locomotion import (
    CLOCK_DIM,
    GaitClock,
    LocomotionPolicy,
    build_observation,
    clock_features,
    load_policy,
    observation_dim,
    observation_terms,
)
from hlc.locomotion.evaluate import Segment, track
from hlc.locomotion.expert import QPExpert
from hlc.locomotion.train import LowLevelTrainConfig, train_lowlevel
from hlc.lowlevel import LowLevelCommand, make_lowlevel
from hlc.lowlevel.rl import DEFAULT_CHECKPOINT, RLLowLevel


def test_observation_dims_come_from_the_terms():
    for variant, n_act in (("legs", 12), ("full", 18)):
        terms = dict(observation_terms(variant))
        assert terms["last_action"] == n_act
        assert terms["clock"] == CLOCK_DIM
        assert observation_dim(variant) == sum(terms.values())
        assert LocomotionPolicy(variant).obs_dim == observation_dim(variant)
    with pytest.raises(ValueError, match="variant must be one of"):
        observation_terms("arms")


def test_build_observation_refuses_a_wrong_size():
    args = dict(
        base_rot=np.eye(3),
        lin_vel=np.zeros(3),
        ang_vel=np.zeros(3),
        joint_pos=np.zeros(18),
        joint_vel=np.zeros(18),
        last_action=np.zeros(12),
        command=(0.3, 0.0),
        base_ref_error=np.zeros(3),
        ee_target_base=(np.zeros(3), np.eye(3)),
        clock=np.zeros(CLOCK_DIM),
    )
    obs = build_observation("legs", **args)
    assert obs.shape == (observation_dim("legs"),)
    np.testing.assert_allclose(obs[6:9], [0, 0, -1])  # gravity, level base
    with pytest.raises(ValueError, match="layout"):
        build_observation("full", **args)  # 12 actions where full needs 18


def test_gait_clock_follows_the_controller_schedule():
    """The backend's own clock equals the QP controller's gait tick for tick."""
    ll = RLLowLevel(policy=LocomotionPolicy("legs"))
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    expert = QPExpert(ll, data)
    clock = GaitClock()
    # stand, trot forward, turn, stop (the trot ends 0.5 s after the last command)
    plan = [(0.0, 0.0)] * 10 + [(0.3, 0.0)] * 40 + [(0.0, 0.5)] * 30 + [(0.0, 0.0)] * 60
    seen = set()
    for v, w in plan:
        expert.label(data, v, w)  # ticks the controller's gait (the state is not stepped)
        f = clock.update(v, w, ll.control_dt)
        np.testing.assert_allclose(f, clock_features(expert.controller.gait))
        seen.add(expert.controller.gait.gait.name)
    assert seen == {"stand", "trot"}
    assert clock.scheduler.gait.name == "stand"


def test_clock_and_tracker_take_over_the_controller_mid_trot():
    """A clock that takes over the controller's schedule goes on exactly as the controller."""
    ll = RLLowLevel(policy=LocomotionPolicy("legs"))
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    expert = QPExpert(ll, data)
    ctl = expert.controller
    plan = [(0.3, 0.0)] * 23 + [(0.0, 0.0)] * 40 + [(0.0, 0.5)] * 20 + [(0.0, 0.0)] * 50
    for v, w in plan[:23]:
        expert.label(data, v, w)
    assert ctl.gait.gait.name == "trot" and ctl.gait.swing_legs()
    clock = GaitClock()
    clock.take_over(ctl.gait_switch)
    ll.tracker.take_over(ctl.base_ref)
    np.testing.assert_array_equal(ll.tracker.ref_xy, ctl.ref_xy)
    assert ll.tracker.ref_yaw == ctl.ref_yaw
    np.testing.assert_array_equal(clock.features(), clock_features(ctl.gait))
    for v, w in plan[23:]:
        expert.label(data, v, w)
        np.testing.assert_array_equal(clock.update(v, w, ll.control_dt), clock_features(ctl.gait))
        assert clock.idle_time == ctl.gait_switch.idle_time
    assert clock.scheduler.gait.name == "stand"
    with pytest.raises(AttributeError):
        ctl.gait = clock.scheduler  # the schedule is the gait switch's to advance


def test_expert_walks_the_pd_scene():
    """The QP's torques as 50 Hz PD targets walk the rl scene at the commanded speed."""
    ll = RLLowLevel(policy=LocomotionPolicy("legs"))
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    expert = QPExpert(ll, data)
    vs = []
    for i in range(200):  # 4 s: walk, then turn
        cmd = (0.3, 0.0) if i < 150 else (0.2, 0.5)
        ll.command = cmd
        targets = expert.label(data, *cmd)
        # the backend's replica of the controller's base reference matches it
        ll.track_reference(data, expert.controller.gait_switch)
        ctl = expert.controller
        np.testing.assert_allclose(ll.tracker.ref_xy, ctl.ref_xy, atol=1e-9)
        assert ll.tracker.ref_yaw == pytest.approx(ctl.ref_yaw, abs=1e-9)
        data.ctrl[ll._act_leg] = targets[:12]
        ll._ik_tick(data)
        mujoco.mj_step(scene.model, data, ll.steps_per_tick)
        if 100 <= i < 150:
            mujoco.mj_forward(scene.model, data)
            vs.append(ll.base_velocity(data)[0][0])
    assert not ll.fallen(data)
    assert expert.failures == 0
    assert abs(np.mean(vs) - 0.3) < 0.03  # measured 0.302
    assert np.sqrt(np.mean((np.array(vs) - 0.3) ** 2)) < 0.06  # measured 0.028


def test_checkpoint_layout_mismatch_is_refused(tmp_path):
    policy = LocomotionPolicy("legs", hidden_dims=(16,))
    path = tmp_path / "p.pt"
    policy.save(path)
    assert load_policy(path).obs_dim == policy.obs_dim
    ckpt = torch.load(path, weights_only=False)
    terms = ckpt["meta"]["observation_terms"]
    ckpt["meta"]["observation_terms"] = [t for t in terms if t[0] != "clock"]
    torch.save(ckpt, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="observation layout mismatch.*clock"):
        load_policy(tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="observation layout mismatch"):
        RLLowLevel(tmp_path / "bad.pt")
    with pytest.raises(FileNotFoundError, match="locomotion checkpoint not found"):
        make_lowlevel("rl", checkpoint=tmp_path / "missing.pt")


@pytest.mark.parametrize("name, ee_tol", [("legs.pt", 0.02), ("full.pt", 0.05)])
def test_shipped_checkpoint_walks_5s_at_0_3(name, ee_tol):
    """Each shipped policy (rl backend) walks 5 s at 0.3 m/s on the plane without falling."""
    ll = make_lowlevel("rl", checkpoint=DEFAULT_CHECKPOINT.parent / name)
    assert ll.variant == name.removesuffix(".pt")
    assert ll.policy.provenance.get("command", "").startswith("hlc train-lowlevel")
    r = track(ll, [Segment(1.0), Segment(5.0, 0.3)])
    assert r["falls"] == 0
    assert r["v_x_rmse"] < 0.1, r  # measured: legs 0.015, full 0.026
    assert r["ee_error_mean"] < ee_tol, r  # measured: legs 3.8 mm, full 22 mm


def test_rl_backend_turns_and_follows_ee_deltas():
    ll = make_lowlevel("rl")
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    _, q0 = ll.base_pose(data)
    for _ in range(30):
        st = ll.step(data, LowLevelCommand(yaw_rate=0.5), 0.1)
        assert st.ok, st
    _, q1 = ll.base_pose(data)
    yaw = lambda q: 2 * np.arctan2(q[3], q[0])  # noqa: E731
    assert 0.8 < yaw(q1) - yaw(q0) < 1.8  # 1.5 rad commanded, the first ~0.3 s starts the trot
    p0, _ = ll.ee_target()
    for _ in range(5):
        ll.step(data, LowLevelCommand(ee_delta=[0.0, 0.0, 0.02, 0, 0, 0]), 0.1)
    p1, _ = ll.ee_target()
    assert p1[2] - p0[2] == pytest.approx(0.1, abs=0.01)


def test_dagger_training_round_trip(tmp_path):
    """Two tiny DAgger rounds: the network learns, files are written, the policy loads."""
    cfg = LowLevelTrainConfig(
        rounds=2, ticks=20, envs_per_worker=1, workers=1, epochs=2, run_dir=tmp_path / "r"
    )
    torch.manual_seed(0)
    init = LocomotionPolicy("legs", cfg.hidden_dims).state_dict()
    policy = train_lowlevel(cfg, progress=False, command="test")
    changed = [k for k, v in policy.state_dict().items() if k.startswith("mlp")]
    assert any(not torch.equal(init[k], policy.state_dict()[k]) for k in changed)
    history = json.loads((tmp_path / "r" / "history.json").read_text())
    assert [h["round"] for h in history] == [0, 1]
    assert history[0]["beta"] == 1.0 and history[1]["samples"] == 40
    assert np.isfinite(history[-1]["loss"])
    loaded = load_policy(tmp_path / "r" / "policy.pt")
    obs = torch.randn(3, loaded.obs_dim)
    torch.testing.assert_close(loaded(obs), policy(obs))
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["command"] == "test" and "walk_0.3" in summary


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("rounds", 0, "rounds must be an integer >= 1"),
        ("variant", "arms", "variant must be"),
        ("beta_decay", 1.5, "beta_decay must be in"),
        ("amplitude_end", 0.5, "amplitude_end must be in"),
        ("device", "tpu", "device must be"),
    ],
)
def test_train_config_rejects_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        LowLevelTrainConfig(**{field: value})


def test_shipped_checkpoint_is_the_default():
    assert DEFAULT_CHECKPOINT.is_file()
    assert DEFAULT_CHECKPOINT.stat().st_size < 2_000_000


def test_numpy_act_matches_forward_and_follows_weight_changes():
    torch.manual_seed(1)
    policy = LocomotionPolicy("full", hidden_dims=(32, 16))
    policy.obs_normalizer.train()
    policy.obs_normalizer.update(torch.randn(64, policy.obs_dim) * 3 + 1)
    policy.eval()
    obs = np.random.default_rng(0).normal(size=policy.obs_dim) * 2
    ref = policy(torch.as_tensor(obs, dtype=torch.float32)).detach().numpy().reshape(-1)
    np.testing.assert_allclose(policy.act(obs), ref, atol=1e-5)
    with torch.no_grad():
        policy.mlp[-1].bias += 1.0
    policy.eval()  # a mode switch drops the cached weights
    np.testing.assert_allclose(policy.act(obs), np.clip(ref + 1.0, -4, 4), atol=1e-5)
