"""Cost of the student encoder and of one TeacherStudentPPO update on synthetic observations.

Run: ``python -m hlc.algorithms.bench [--num-envs 256] [--threads 1]``.
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import torch
from tensordict import TensorDict

from hlc.algorithms.config import TeacherStudentConfig, make_train_cfg
from hlc.algorithms.student_encoder import StudentEncoder
from hlc.algorithms.teacher_student_ppo import TeacherStudentPPO


def synthetic_obs(n: int, proprio: int, privileged: int, shape: int, points: int) -> TensorDict:
    """Random observations with every group TeacherStudentPPO reads (75 % teacher rows)."""
    role = (torch.arange(n) >= round(0.75 * n)).float().unsqueeze(-1)
    return TensorDict(
        {
            "proprio": torch.randn(n, proprio),
            "privileged": torch.randn(n, privileged),
            "shape_latent": torch.randn(n, shape),
            "points": torch.randn(n, points, 3) * 0.1,
            "points_mask": (torch.rand(n, points) > 0.3).float(),
            "role": role,
        },
        batch_size=[n],
    )


def encoder_cost_ms(
    cfg: TeacherStudentConfig, points: int, batch: int = 1024, reps: int = 10
) -> float:
    """Return the student encoder's forward+backward time per cloud [ms]."""
    enc = StudentEncoder(cfg.latent_dim, cfg.student_point_dims, cfg.student_head_dims)
    p = torch.randn(batch, points, 3)
    m = (torch.rand(batch, points) > 0.3).float()
    for _ in range(3):
        enc(p, m).square().sum().backward()
    start = time.perf_counter()
    for _ in range(reps):
        enc(p, m).square().sum().backward()
    return (time.perf_counter() - start) / reps / batch * 1e3


def update_cost_s(cfg: TeacherStudentConfig, num_envs: int, obs: TensorDict, actions: int) -> dict:
    """Return the rollout-side (act) and update times of one iteration [s]."""
    env = SimpleNamespace(num_envs=num_envs, num_actions=actions)
    train_cfg = make_train_cfg(cfg)
    alg = TeacherStudentPPO.construct_algorithm(obs, env, train_cfg, "cpu")  # type: ignore[arg-type]
    rewards, dones = torch.randn(num_envs), torch.zeros(num_envs)
    start = time.perf_counter()
    with torch.inference_mode():
        for _ in range(cfg.num_steps_per_env):
            alg.act(obs)
            alg.process_env_step(obs, rewards, dones, {})
        alg.compute_returns(obs)
    act = time.perf_counter() - start
    start = time.perf_counter()
    alg.update()
    return {"act_s": act, "update_s": time.perf_counter() - start}


def main() -> None:
    """Print the costs."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--proprio", type=int, default=64)
    parser.add_argument("--points", type=int, default=64)
    args = parser.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    cfg = TeacherStudentConfig()
    cost = encoder_cost_ms(cfg, args.points)
    print(f"student encoder fwd+bwd: {cost:.3f} ms/cloud (K={args.points})")
    obs = synthetic_obs(args.num_envs, args.proprio, 9, 64, args.points)
    costs = update_cost_s(cfg, args.num_envs, obs, 9)
    steps = args.num_envs * cfg.num_steps_per_env
    total = costs["act_s"] + costs["update_s"]
    print(
        f"N={args.num_envs}, T={cfg.num_steps_per_env}: act {costs['act_s']:.2f} s, "
        f"update {costs['update_s']:.2f} s -> learning side alone {steps / total:.0f} env-steps/s"
    )


if __name__ == "__main__":
    main()
