"""Concurrent teacher-student PPO on a tiny point-mass VecEnv with every observation group."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from hlc.algorithms import (
    TeacherStudentActor,
    TeacherStudentConfig,
    TeacherStudentPPO,
    export_jit,
    export_onnx,
    make_train_cfg,
)
from hlc.algorithms.export import make_export_policy
from hlc.algorithms.ppo_params import PPO_FIELDS
from hlc.algorithms.two_stage import run_two_stage, two_stage_train_cfgs

NUM_ACTIONS = 3  # 2 used (velocity), 1 ignored: the algorithm must not assume 9
NUM_POINTS = 16
SHAPE_DIM = 4


class PointMassEnv(VecEnv):
    """A 2-D point mass that must reach a goal.

    The goal's offset from the mass is in "privileged"; "points" holds noisy samples around
    the goal (some masked out), so the student can locate it; "shape_latent" codes the
    per-episode spread of the cloud (visible to the student in the points' scatter).
    Reward: minus the distance to the goal [m].
    """

    def __init__(self, num_envs: int = 64, teacher_fraction: float = 0.75, seed: int = 0) -> None:
        self.num_envs = num_envs
        self.num_actions = NUM_ACTIONS
        self.max_episode_length = 20
        self.device = "cpu"
        self.cfg = {"name": "point_mass"}
        self.teacher_fraction = teacher_fraction
        self.num_teacher_envs = round(teacher_fraction * num_envs)
        self.gen = torch.Generator().manual_seed(seed)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.pos = torch.zeros(num_envs, 2)
        self.goal = torch.zeros(num_envs, 2)
        self.spread = torch.zeros(num_envs, 1)
        self.last_action = torch.zeros(num_envs, NUM_ACTIONS)
        self.role = torch.zeros(num_envs, 1)
        self.role[self.num_teacher_envs :] = 1.0
        self._reset(torch.arange(num_envs))

    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(*shape, generator=self.gen) * 2.0 - 1.0

    def _reset(self, ids: torch.Tensor) -> None:
        n = len(ids)
        self.pos[ids] = 0.0
        self.goal[ids] = self._rand(n, 2)
        self.spread[ids] = 0.1 + 0.05 * self._rand(n, 1)
        self.last_action[ids] = 0.0
        self.episode_length_buf[ids] = 0

    def get_observations(self) -> TensorDict:
        n = self.num_envs
        rel = self.goal - self.pos
        noise = self.spread.unsqueeze(1) * torch.randn(n, NUM_POINTS, 2, generator=self.gen)
        points = torch.cat([rel.unsqueeze(1) + noise, torch.zeros(n, NUM_POINTS, 1)], dim=-1)
        mask = (torch.rand(n, NUM_POINTS, generator=self.gen) > 0.3).float()
        proprio = torch.cat([self.pos, self.last_action], dim=-1)
        return TensorDict(
            {
                "proprio": proprio,
                "privileged": rel,
                "shape_latent": self.shape_latent(),
                "points": points,
                "points_mask": mask,
                "role": self.role.clone(),
            },
            batch_size=[n],
        )

    def shape_latent(self) -> torch.Tensor:
        s = (self.spread - 0.1) / 0.05
        return torch.cat([s ** (i + 1) for i in range(SHAPE_DIM)], dim=-1)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        a = actions.clamp(-1.0, 1.0)
        self.pos += 0.15 * a[:, :2]
        self.last_action = a.clone()
        self.episode_length_buf += 1
        reward = -(self.goal - self.pos).norm(dim=-1)
        time_outs = self.episode_length_buf >= self.max_episode_length
        ids = torch.nonzero(time_outs).squeeze(-1)
        if len(ids) > 0:
            self._reset(ids)
        return self.get_observations(), reward, time_outs.float(), {"time_outs": time_outs.float()}


@pytest.fixture(autouse=True)
def one_thread() -> object:
    """Run torch on one thread (the CI machine's cores are shared); restore afterwards."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def small_cfg(**overrides: object) -> TeacherStudentConfig:
    base = dict(
        num_steps_per_env=16,
        num_mini_batches=2,
        num_learning_epochs=4,
        policy_hidden_dims=(64, 64),
        critic_hidden_dims=(64, 64),
        latent_dim=8,
        teacher_encoder_hidden_dims=(32,),
        student_point_dims=(16, 32),
        student_head_dims=(32,),
        init_std=0.5,
        learning_rate=1e-3,
        rec_learning_rate=3e-3,
    )
    base.update(overrides)
    return TeacherStudentConfig(**base)  # type: ignore[arg-type]


def make_runner(cfg: TeacherStudentConfig, num_envs: int = 64, seed: int = 0) -> OnPolicyRunner:
    torch.manual_seed(seed)
    env = PointMassEnv(num_envs=num_envs, seed=seed)
    return OnPolicyRunner(env, make_train_cfg(cfg), log_dir=None, device="cpu")


def record_losses(runner: OnPolicyRunner) -> list[dict[str, float]]:
    """Wrap the algorithm's update so each iteration's loss dict is kept."""
    history: list[dict[str, float]] = []
    update = runner.alg.update

    def wrapped() -> dict[str, float]:
        out = update()
        history.append(out)
        return out

    runner.alg.update = wrapped  # type: ignore[method-assign]
    return history


def rollout_obs(env: PointMassEnv, steps: int = 8) -> TensorDict:
    """Observations of a few random-action steps, flattened to (steps * N,)."""
    frames = []
    for _ in range(steps):
        frames.append(env.get_observations())
        env.step(torch.randn(env.num_envs, env.num_actions, generator=env.gen))
    return torch.cat(frames, dim=0)


def snapshot(alg: TeacherStudentPPO) -> dict[str, torch.Tensor]:
    params = {f"actor.{k}": v.detach().clone() for k, v in alg.actor.named_parameters()}
    params.update({f"critic.{k}": v.detach().clone() for k, v in alg.critic.named_parameters()})
    return params


def changed(before: dict[str, torch.Tensor], alg: TeacherStudentPPO) -> set[str]:
    after = snapshot(alg)
    return {k for k in before if not torch.equal(before[k], after[k])}


# Config ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("latent_dim", 0),
        ("learning_rate", -1.0),
        ("gamma", 1.5),
        ("schedule", "cosine"),
        ("policy_hidden_dims", ()),
        ("rec_rows", "teacher"),
        ("distill_gradient_length", 7),
        ("teacher_groups", ("proprio",)),
    ],
)
def test_config_rejects_bad_field(field: str, value: object) -> None:
    expected = "observation group names" if field == "teacher_groups" else field
    with pytest.raises(ValueError, match=expected):
        TeacherStudentConfig(**{field: value})  # type: ignore[arg-type]


def _ppo_configs():
    from hlc.locomotion.finetune import PPOFinetuneConfig
    from hlc.locomotion.finetune import make_train_cfg as finetune_train_cfg

    def finetune_cfg(cfg):
        return finetune_train_cfg(
            cfg, dataclasses.make_dataclass("P", [("hidden_dims", tuple)])((8,))
        )

    return [(TeacherStudentConfig, make_train_cfg), (PPOFinetuneConfig, finetune_cfg)]


@pytest.mark.parametrize("which", [0, 1], ids=["teacher_student", "ppo_finetune"])
def test_both_ppo_configs_check_and_pass_on_every_ppo_field(which: int) -> None:
    cls, train_cfg = _ppo_configs()[which]
    changed = {
        "learning_rate": 3e-3,
        "schedule": "fixed",
        "desired_kl": 0.02,
        "num_learning_epochs": 3,
        "num_mini_batches": 2,
        "clip_param": 0.3,
        "gamma": 0.9,
        "lam": 0.8,
        "value_loss_coef": 0.5,
        "entropy_coef": 0.01,
        "max_grad_norm": 0.7,
    }
    assert set(changed) == set(PPO_FIELDS)
    algorithm = train_cfg(cls(**changed))["algorithm"]
    assert {k: algorithm[k] for k in PPO_FIELDS} == changed
    assert algorithm["use_clipped_value_loss"] is True
    bad = {
        "learning_rate": float("inf"),
        "schedule": "cosine",
        "desired_kl": 0.0,
        "num_learning_epochs": 0,
        "num_mini_batches": True,
        "clip_param": -0.1,
        "gamma": 1.01,
        "lam": -0.5,
        "value_loss_coef": float("nan"),
        "entropy_coef": -1e-3,
        "max_grad_norm": "1",
    }
    for name, value in bad.items():
        with pytest.raises(ValueError, match=f"^{name} must"):
            cls(**{name: value})


def test_config_is_frozen_and_train_cfg_resolves() -> None:
    cfg = TeacherStudentConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.latent_dim = 4  # type: ignore[misc]
    train_cfg = make_train_cfg(cfg)
    assert train_cfg["algorithm"]["learning_rate"] == 5e-4
    assert train_cfg["actor"]["hidden_dims"] == [128, 128, 128]
    assert train_cfg["actor"]["activation"] == "elu"
    from rsl_rl.utils import resolve_callable

    assert resolve_callable(train_cfg["algorithm"]["class_name"]) is TeacherStudentPPO
    assert resolve_callable(train_cfg["actor"]["class_name"]) is TeacherStudentActor
    assert resolve_callable("hlc.algorithms:TeacherStudentPPO") is TeacherStudentPPO


def test_missing_obs_set_is_refused() -> None:
    train_cfg = make_train_cfg(small_cfg())
    del train_cfg["obs_groups"]["student_points"]
    with pytest.raises(ValueError, match="student_points"):
        OnPolicyRunner(PointMassEnv(8), train_cfg, log_dir=None)
    train_cfg = make_train_cfg(small_cfg())
    train_cfg["obs_groups"]["critic"].append("points")
    with pytest.raises(ValueError, match="points"):
        OnPolicyRunner(PointMassEnv(8), train_cfg, log_dir=None)


# Model ----------------------------------------------------------------------------------------
def test_rows_use_their_own_encoder() -> None:
    runner = make_runner(small_cfg(), num_envs=16)
    actor = runner.alg.get_policy()
    obs = runner.env.get_observations()
    student = obs["role"].squeeze(-1) > 0.5
    with torch.no_grad():
        base = actor(obs)
        moved = obs.clone()
        moved["points"] = moved["points"] + 0.5
        d_points = (actor(moved) - base).abs().amax(dim=-1)
        moved = obs.clone()
        moved["privileged"] = moved["privileged"] + 0.5
        moved["shape_latent"] = moved["shape_latent"] - 0.5
        d_priv = (actor(moved) - base).abs().amax(dim=-1)
    assert base.shape == (16, NUM_ACTIONS)
    assert torch.all(d_points[student] > 0) and torch.all(d_points[~student] == 0)
    assert torch.all(d_priv[~student] > 0) and torch.all(d_priv[student] == 0)


def test_student_gradient_reaches_only_student_encoder() -> None:
    runner = make_runner(small_cfg(), num_envs=16)
    actor = runner.alg.get_policy()
    obs = runner.env.get_observations()
    obs["role"][:] = 1.0
    actor(obs).sum().backward()
    assert all(p.grad is None for p in actor.teacher_encoder.parameters())
    assert all(p.grad is not None for p in actor.student_encoder.parameters())


def test_empty_cloud_pools_to_zero_features() -> None:
    runner = make_runner(small_cfg(), num_envs=8)
    actor = runner.alg.get_policy()
    obs = runner.env.get_observations()
    obs["points_mask"][:] = 0.0
    a = actor.student_latent(obs)
    obs["points"] = obs["points"] * 10.0
    assert torch.isfinite(a).all() and torch.equal(a, actor.student_latent(obs))


# Algorithm ------------------------------------------------------------------------------------
def test_training_runs_losses_finite_and_rec_decreases() -> None:
    runner = make_runner(small_cfg())
    history = record_losses(runner)
    runner.learn(10)
    assert len(history) == 10
    for losses in history:
        assert {"value", "surrogate", "entropy", "rec", "surrogate_student"} <= losses.keys()
        assert all(np.isfinite(v) for v in losses.values())
    rec = [h["rec"] for h in history]
    assert np.mean(rec[-3:]) < 0.5 * rec[0], rec


def test_same_seed_same_numbers() -> None:
    results = []
    for _ in range(2):
        runner = make_runner(small_cfg(), num_envs=16)
        history = record_losses(runner)
        runner.learn(2)
        results.append(history)
    assert results[0] == results[1]


@pytest.mark.parametrize("use_rec_loss", [True, False])
def test_rec_step_changes_only_the_student_encoder(use_rec_loss: bool) -> None:
    runner = make_runner(small_cfg(use_rec_loss=use_rec_loss), num_envs=16)
    alg: TeacherStudentPPO = runner.alg  # type: ignore[assignment]
    obs = rollout_obs(runner.env)  # type: ignore[arg-type]
    before = snapshot(alg)
    loss = alg.update_reconstruction(obs)
    assert np.isfinite(loss) and loss > 0
    diff = changed(before, alg)
    if use_rec_loss:
        encoder = {k for k in before if k.startswith("actor.student_encoder.")}
        assert diff == encoder
    else:
        assert diff == set()


def test_ppo_update_changes_shared_parameters() -> None:
    runner = make_runner(small_cfg(use_rec_loss=False), num_envs=16)
    before = snapshot(runner.alg)  # type: ignore[arg-type]
    runner.learn(1)
    diff = changed(before, runner.alg)  # type: ignore[arg-type]
    for prefix in ("actor.mlp.", "actor.teacher_encoder.", "actor.student_encoder.", "critic.mlp."):
        assert any(k.startswith(prefix) for k in diff), prefix


def test_save_load_round_trip(tmp_path: object) -> None:
    runner = make_runner(small_cfg())
    runner.learn(2)
    path = str(tmp_path / "model.pt")  # type: ignore[operator]
    runner.save(path)
    other = make_runner(small_cfg(), seed=1)
    other.load(path)
    assert other.current_learning_iteration == runner.current_learning_iteration
    obs = runner.env.get_observations()
    a = runner.get_inference_policy()(obs)
    b = other.get_inference_policy()(obs)
    assert torch.equal(a, b)
    s1 = runner.alg.rec_optimizer.state_dict()["state"]  # type: ignore[attr-defined]
    s2 = other.alg.rec_optimizer.state_dict()["state"]  # type: ignore[attr-defined]
    assert s1.keys() == s2.keys() and all(
        torch.equal(s1[k]["exp_avg"], s2[k]["exp_avg"]) for k in s1
    )
    n1 = runner.alg.get_policy().obs_normalizer
    n2 = other.alg.get_policy().obs_normalizer
    assert torch.equal(n1._mean, n2._mean) and torch.equal(n1.count, n2.count)


# Export ---------------------------------------------------------------------------------------
def eager_actions(actor: TeacherStudentActor, obs: TensorDict, role: float) -> torch.Tensor:
    obs = obs.clone()
    obs["role"][:] = role
    with torch.no_grad():
        return actor(obs)


def export_inputs(obs: TensorDict, role: str) -> tuple[torch.Tensor, ...]:
    if role == "teacher":
        return obs["proprio"], obs["privileged"], obs["shape_latent"]
    return obs["proprio"], obs["points"], obs["points_mask"]


@pytest.mark.parametrize("role", ["teacher", "student"])
def test_exports_match_eager(role: str, tmp_path: object) -> None:
    runner = make_runner(small_cfg(student_uses_proprio=True), num_envs=8)
    runner.learn(1)  # non-trivial normalizer statistics
    actor = runner.alg.get_policy().eval()
    obs = runner.env.get_observations()
    expected = eager_actions(actor, obs, 0.0 if role == "teacher" else 1.0)
    inputs = export_inputs(obs, role)

    jit_path = export_jit(actor, str(tmp_path / f"{role}.pt"), role)  # type: ignore[operator]
    jit_out = torch.jit.load(jit_path)(*inputs)
    torch.testing.assert_close(jit_out, expected, rtol=1e-5, atol=1e-6)

    from onnx.reference import ReferenceEvaluator

    onnx_path = export_onnx(actor, str(tmp_path / f"{role}.onnx"), role)  # type: ignore[operator]
    names = ["proprio", "privileged", "shape_latent"] if role == "teacher" else None
    names = names or ["proprio", "points", "points_mask"]
    feeds = {n: x.numpy() for n, x in zip(names, inputs, strict=True)}
    (onnx_out,) = ReferenceEvaluator(onnx_path).run(None, feeds)
    np.testing.assert_allclose(onnx_out, expected.numpy(), rtol=1e-4, atol=1e-5)


def test_runner_exporters_use_the_student_policy(tmp_path: object) -> None:
    runner = make_runner(small_cfg(), num_envs=8)
    runner.export_policy_to_jit(str(tmp_path), "policy.pt")  # type: ignore[arg-type]
    actor = runner.alg.get_policy().eval()
    obs = runner.env.get_observations()
    out = torch.jit.load(str(tmp_path / "policy.pt"))(*export_inputs(obs, "student"))  # type: ignore[operator]
    torch.testing.assert_close(out, eager_actions(actor, obs, 1.0))

    from onnx.reference import ReferenceEvaluator

    runner.export_policy_to_onnx(str(tmp_path), "policy.onnx")  # type: ignore[arg-type]
    feeds = dict(
        zip(["proprio", "points", "points_mask"], export_inputs(obs, "student"), strict=True)
    )
    (onnx_out,) = ReferenceEvaluator(str(tmp_path / "policy.onnx")).run(  # type: ignore[operator]
        None, {k: v.numpy() for k, v in feeds.items()}
    )
    np.testing.assert_allclose(
        onnx_out, eager_actions(actor, obs, 1.0).numpy(), rtol=1e-4, atol=1e-5
    )
    with pytest.raises(ValueError, match="role"):
        make_export_policy(actor, "critic")


# Learning sanity ------------------------------------------------------------------------------
def greedy_return(runner: OnPolicyRunner, role: float, seed: int = 123) -> float:
    """Mean reward per step of the deterministic policy over one episode, one role for all."""
    env = PointMassEnv(num_envs=64, seed=seed)
    env.role[:] = role
    policy = runner.get_inference_policy()
    obs, total = env.get_observations(), 0.0
    with torch.no_grad():
        for _ in range(env.max_episode_length):
            obs, reward, _, _ = env.step(policy(obs))
            total += reward.mean().item()
    runner.alg.train_mode()
    return total / env.max_episode_length


def test_teacher_learns_to_reach_the_goal() -> None:
    runner = make_runner(small_cfg(), num_envs=128)
    before_teacher = greedy_return(runner, 0.0)
    start = time.perf_counter()
    runner.learn(25)
    elapsed = time.perf_counter() - start
    after_teacher = greedy_return(runner, 0.0)
    after_student = greedy_return(runner, 1.0)
    # Standing still scores about -0.77 per step; reaching the goal quickly scores about -0.2.
    assert after_teacher > before_teacher + 0.2, (before_teacher, after_teacher)
    assert after_teacher > -0.45, after_teacher
    assert after_student > before_teacher, (before_teacher, after_student)
    assert elapsed < 60.0, elapsed  # about 6 s on one free core


# Two-stage baseline ---------------------------------------------------------------------------
def test_two_stage_baseline_runs(tmp_path: object) -> None:
    cfg = small_cfg()
    cfgs = two_stage_train_cfgs(cfg)
    assert cfgs.teacher["algorithm"]["class_name"] == "rsl_rl.algorithms:PPO"
    assert cfgs.student["algorithm"]["class_name"] == "rsl_rl.algorithms:Distillation"
    envs: list[PointMassEnv] = []

    def make_env(teacher_fraction: float) -> PointMassEnv:
        envs.append(PointMassEnv(num_envs=32, teacher_fraction=teacher_fraction))
        return envs[-1]

    result = run_two_stage(make_env, cfg, 2, 2, str(tmp_path))
    assert [e.num_teacher_envs for e in envs] == [32, 0]
    teacher = torch.load(result.teacher_checkpoint, weights_only=False)
    student = torch.load(result.student_checkpoint, weights_only=False)
    t_actor = teacher["actor_state_dict"]
    for key, value in student["teacher_state_dict"].items():
        assert torch.equal(value, t_actor[key]), key
    # The student policy MLP started from the teacher's and was then trained.
    moved = [
        k
        for k in t_actor
        if k.startswith("mlp.") and not torch.equal(t_actor[k], student["student_state_dict"][k])
    ]
    assert moved
    assert student["student_state_dict"].keys() == t_actor.keys()
    # A concurrent-PPO runner (as `hlc eval` builds) loads the two-stage checkpoints.
    runner = make_runner(cfg, num_envs=8)
    runner.load(result.student_checkpoint)
    state = runner.alg.get_policy().state_dict()
    assert all(torch.equal(state[k], v) for k, v in student["student_state_dict"].items())
    runner.load(result.teacher_checkpoint, load_cfg={"actor": True})
    state = runner.alg.get_policy().state_dict()
    assert all(torch.equal(state[k], v) for k, v in t_actor.items())
