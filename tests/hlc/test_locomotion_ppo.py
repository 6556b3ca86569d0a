"""PPO fine-tuning of the learned low level: the batched env, its rewards, the weight copy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import torch

from hlc.locomotion import LocomotionPolicy, build_observation, observation_dim
from hlc.locomotion.finetune import (
    PPOFinetuneConfig,
    build_runner,
    finetune_ppo,
    policy_from_actor,
)
from hlc.locomotion.ppo_env import (
    PRIVILEGED_TERMS,
    PPOEnvConfig,
    PPOLocomotionEnv,
    RewardState,
    clock_contact,
    joint_limits,
    policy_observations,
    quat_to_mat,
    track_lin_vel,
    track_yaw_rate,
)
from hlc.lowlevel.non_phased import leg_stand
from hlc.lowlevel.rl import RLLowLevel

SMALL = PPOEnvConfig(num_envs=3, relief_levels=(0.02,), seed=3)


def _policy(seed: int = 0) -> LocomotionPolicy:
    """A random policy with non-trivial normalizer statistics."""
    torch.manual_seed(seed)
    policy = LocomotionPolicy("legs", (32, 32))
    policy.obs_normalizer.train()
    policy.obs_normalizer.update(torch.randn(256, policy.obs_dim) * 2.0 + 0.5)
    return policy.eval()


@pytest.fixture(scope="module")
def env() -> PPOLocomotionEnv:
    return PPOLocomotionEnv(SMALL)


def test_env_smoke_shapes_finite(env):
    dim = observation_dim("legs")
    obs = env.get_observations()
    assert obs["policy"].shape == (3, dim)
    assert obs["critic"].shape == (3, dim + sum(d for _, d in PRIVILEGED_TERMS))
    assert env.num_actions == 12 and env.max_episode_length == 500
    rng = np.random.default_rng(0)
    for k in range(10):
        a = torch.zeros(3, 12) if k < 5 else torch.as_tensor(rng.normal(0, 0.5, (3, 12)))
        obs, rew, done, extras = env.step(a)
        for group in ("policy", "critic"):
            assert torch.isfinite(obs[group]).all()
        assert rew.shape == (3,) and torch.isfinite(rew).all()
        assert done.dtype == torch.bool and extras["time_outs"].dtype == torch.bool
    # the critic group starts with the policy observation
    torch.testing.assert_close(obs["critic"][:, :dim], obs["policy"])


def test_policy_observation_is_the_rl_backends(env):
    """Each row equals RLLowLevel.observe on that simulation (same EE target and clock)."""
    obs = env.observation_arrays["policy"]
    policy = LocomotionPolicy("legs")
    for r in range(env.num_envs):
        sim = int(env.row_sim[r])
        ll = RLLowLevel(policy=policy)
        ll.bind(env.sb.groups[env._group_of[sim]].scene)
        data = env.sb.get_data(sim)
        ll.ee_rel = pin.SE3(env.ee_rel[1], env.ee_rel[0])
        ll.last_action = env.last_action[r]
        ll.command = tuple(env.command[r])
        ll.ref_error = env.ref_error[r]
        np.testing.assert_allclose(ll.observe(data, env.clock[r]), obs[r], atol=1e-5)


def test_policy_observations_match_build_observation():
    rng = np.random.default_rng(1)
    n = 4
    rot = quat_to_mat(rng.normal(size=(n, 4)))
    args = [
        rot,
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 18)),
        rng.normal(size=(n, 18)),
        rng.normal(size=(n, 12)),
        rng.normal(size=(n, 2)),
        rng.normal(size=(n, 3)),
        (rng.normal(size=(n, 3)), quat_to_mat(rng.normal(size=(n, 4)))),
        rng.normal(size=(n, 17)),
    ]
    out = policy_observations(*args)
    for i in range(n):
        row = [a[i] for a in args[:8]] + [(args[8][0][i], args[8][1][i]), args[9][i]]
        np.testing.assert_allclose(out[i], build_observation("legs", *row), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0)


def _state(**kw) -> RewardState:
    n = 2
    base = dict(
        lin_vel=np.zeros((n, 3)),
        ang_vel=np.zeros((n, 3)),
        command=np.zeros((n, 2)),
        leg_pos=np.tile(leg_stand(), (n, 1)),
        leg_torque=np.zeros((n, 12)),
        action=np.zeros((n, 12)),
        last_action=np.zeros((n, 12)),
        base_height=np.full(n, 0.5),
        contact=np.ones((n, 4), bool),
        clock_contact=np.ones((n, 4), bool),
        fallen=np.zeros(n, bool),
    )
    return RewardState(**{**base, **kw})


def test_reward_terms_on_a_hand_built_state():
    cfg = PPOEnvConfig()
    s = _state(
        lin_vel=np.array([[0.3, 0.0, 0.0], [0.1, 0.2, 0.0]]),
        ang_vel=np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.0]]),
        command=np.array([[0.3, 0.5], [0.4, 0.0]]),
        contact=np.array([[1, 1, 0, 0], [1, 1, 1, 1]], bool),
        clock_contact=np.array([[1, 0, 0, 1], [1, 1, 1, 1]], bool),
    )
    np.testing.assert_allclose(track_lin_vel(s, cfg), [1.0, np.exp(-(0.09 + 0.04) / 0.1)])
    np.testing.assert_allclose(track_yaw_rate(s, cfg), [1.0, 1.0])
    np.testing.assert_allclose(clock_contact(s, cfg), [0.5, 1.0])
    np.testing.assert_allclose(joint_limits(s, cfg), 0.0)  # stand pose: inside
    bent = _state(leg_pos=np.tile(leg_stand(), (2, 1)) + np.array([[0.0, 0.0, -5.0] * 4] * 2))
    assert (joint_limits(bent, cfg) > 0).all()


def test_time_out_and_curriculum_move_the_level():
    cfg = dataclasses.replace(
        SMALL, terrains=("heightfield",), num_envs=2, relief_levels=(0.02, 0.05), episode_s=0.1
    )
    env = PPOLocomotionEnv(cfg)
    amp = [env.sb.groups[env._group_of[s]].key[-1] for s in env.row_sim]
    assert amp == [0.02, 0.02] and list(env.row_level) == [0, 0]
    env.command[:] = 0.0  # standing tracks well: promoted at the time-out (no redraw < 2 s)
    for _ in range(4):
        _, _, done, extras = env.step(torch.zeros(2, 12))
        assert not done.any()
    _, _, done, extras = env.step(torch.zeros(2, 12))
    assert done.all() and extras["time_outs"].all()
    assert list(env.row_level) == [1, 1]
    amp = [env.sb.groups[env._group_of[s]].key[-1] for s in env.row_sim]
    assert amp == [0.05, 0.05]  # the rows took simulations of the next relief level
    assert "Curriculum/level_heightfield" in extras["log"]
    # a fall (robot upside down) is a termination, not a time-out, and demotes
    g = env.groups[env._group_of[env.row_sim[0]]]
    loc = env._local_of[env.row_sim[0]]
    q = g.views["qpos"][loc].copy()
    q[3:7] = (0.0, 1.0, 0.0, 0.0)
    g.views["qpos"][loc] = q
    _, _, done, extras = env.step(torch.zeros(2, 12))
    assert done[0] and not extras["time_outs"][0]
    assert env.row_level[0] == 0


def test_weight_copy_round_trip():
    policy = _policy()
    cfg = PPOFinetuneConfig(env=SMALL, iterations=1, num_steps_per_env=4)
    runner, env = build_runner(policy, cfg)
    actor = runner.alg.get_policy()
    obs = env.get_observations()
    obs["policy"] = obs["policy"] + torch.randn_like(obs["policy"])
    with torch.no_grad():
        want = policy.mlp(policy.obs_normalizer(obs["policy"]))
        torch.testing.assert_close(actor(obs), want)
        back = policy_from_actor(actor, policy)
        torch.testing.assert_close(back(obs["policy"]), policy(obs["policy"]))
    assert actor.obs_normalizer.until == int(policy.obs_normalizer.count)  # frozen


def test_finetune_two_iterations_changes_parameters():
    policy = _policy(1)
    before = {k: v.clone() for k, v in policy.state_dict().items()}
    cfg = PPOFinetuneConfig(
        env=SMALL, iterations=2, critic_warmup_iterations=1, num_steps_per_env=8
    )
    out = finetune_ppo(policy, cfg)
    for k, v in policy.state_dict().items():
        torch.testing.assert_close(v, before[k])  # the input policy is untouched
    moved = [
        not torch.equal(out.mlp.state_dict()[k], v) for k, v in policy.mlp.state_dict().items()
    ]
    assert all(moved)
    # the frozen normalizer came through unchanged
    torch.testing.assert_close(out.obs_normalizer.state_dict(), policy.obs_normalizer.state_dict())
    assert out.provenance["iterations"] == 2 and out.provenance["env_steps"] == 3 * 3 * 8


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"iterations": 0}, "iterations"),
        ({"init_std": 0.0}, "init_std"),
        ({"device": "tpu"}, "device"),
        ({"gamma": 1.5}, "gamma"),
    ],
)
def test_finetune_config_names_the_bad_field(kw, name):
    with pytest.raises(ValueError, match=name):
        PPOFinetuneConfig(**kw)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"relief_levels": (0.05, 0.02)}, "relief_levels"),
        ({"friction_range": (3.0, 0.3)}, "friction_range"),
        ({"terrains": ("ice",)}, "terrains"),
    ],
)
def test_env_config_names_the_bad_field(kw, name):
    with pytest.raises(ValueError, match=name):
        PPOEnvConfig(**kw)


def test_rows_change_simulations_without_losing_any():
    """Short episodes, easy promotion: rows hop between relief levels every episode."""
    cfg = dataclasses.replace(
        SMALL,
        terrains=("heightfield", "trimesh"),
        num_envs=4,
        relief_levels=(0.02, 0.05),
        episode_s=0.06,
        promote_tracking=0.01,
    )
    env = PPOLocomotionEnv(cfg)
    rng = np.random.default_rng(2)
    levels = set()
    for _ in range(12):
        env.step(torch.as_tensor(rng.normal(0, 0.3, (4, 12))))
        assert len(set(env.row_sim.tolist())) == 4
        for g in env.groups:
            assert (np.diff(g.local) > 0).all()  # mujoco.batch takes sorted ids
        levels |= set(env.row_level.tolist())
    assert levels == {0, 1}


def test_base_reference_is_the_rl_backends():
    """After a reset and one tick, each row's base_ref_error is RLLowLevel's."""
    env = PPOLocomotionEnv(dataclasses.replace(SMALL, seed=8))
    policy = LocomotionPolicy("legs")
    for r in range(env.num_envs):
        sim = int(env.row_sim[r])
        ll = RLLowLevel(policy=policy)
        ll.bind(env.sb.groups[env._group_of[sim]].scene)
        data = env.sb.get_data(sim)
        pos, yaw = ll._base_pos_yaw(data)
        ll.tracker.reset(pos, yaw, data.site_xpos[ll._foot_sites])
        ll.command = tuple(env.command[r])
        ll.clock.update(*ll.command, ll.control_dt)
        np.testing.assert_allclose(ll.track_reference(data), env.ref_error[r], atol=1e-9)
