"""PPO fine-tuning of the DAgger locomotion policy with rsl-rl on ``mujoco.batch``.

:func:`finetune_ppo` starts rsl-rl's standard PPO (``rsl_rl.algorithms.PPO``, through
:class:`hlc.training.runner.HlcRunner`: rsl-rl's ``OnPolicyRunner`` with atomic
checkpoints) on a :class:`~hlc.locomotion.ppo_env.PPOLocomotionEnv` from imitation:

1. the actor is rsl-rl's ``MLPModel`` with the policy's hidden sizes, observation
   normalization and a Gaussian of small initial std (``init_std``); the DAgger policy's
   ``obs_normalizer`` and ``mlp`` weights are copied into it, so its mean action equals
   the policy's. The actor's normalizer is frozen by default (its ``until`` set to its
   sample count): updating it from PPO's rollouts would shift every input of the
   imitation network before any gradient step, a change PPO cannot see or clip;
2. the critic (an ``MLPModel`` on the ``critic`` group: the policy observation plus
   privileged terms, with its own normalization) learns for
   ``critic_warmup_iterations`` with the actor's parameters frozen
   (``requires_grad=False``, so the actor neither moves nor gets Adam state; KL stays 0,
   so the adaptive schedule keeps the warm-up learning rate), so the first actor
   updates see advantages from a fitted value function rather than a random one. The
   warm-up starts the rows at random points of their first episode (rsl-rl's
   ``init_at_random_ep_len``), so episode ends, resets and curriculum moves spread over
   the iterations instead of every row timing out at once;
3. ``iterations`` PPO iterations train both; the actor's weights are copied back into a
   :class:`~hlc.locomotion.policy.LocomotionPolicy` with provenance (the parent's, the
   resolved config, iterations, env-steps, wall time).

With ``run_dir`` the run writes ``config.json``, rsl-rl checkpoints ``model_<it>.pt``
and ``latest.pt`` (atomic), ``history.json``, ``metrics.jsonl`` (every scalar the rsl-rl
logger reports per iteration: losses, rewards, ``Episode_Reward/*``, ``Episode/fall``,
``Curriculum/*``) and the final ``policy.pt``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import torch
from rsl_rl.utils.log_writer import LogWriter

from hlc.algorithms.ppo_params import check_ppo_params, ppo_algorithm_cfg
from hlc.io import atomic_write_json, jsonable
from hlc.locomotion.policy import LocomotionPolicy
from hlc.locomotion.ppo_env import PPOEnvConfig, PPOLocomotionEnv
from hlc.training.runner import HlcRunner

ACTOR_CLASS = "rsl_rl.models:MLPModel"
ALGORITHM_CLASS = "rsl_rl.algorithms:PPO"
DISTRIBUTION_CLASS = "rsl_rl.modules.distribution:GaussianDistribution"


@dataclass(frozen=True)
class PPOFinetuneConfig:
    """Every setting of :func:`finetune_ppo` (validated on construction)."""

    env: PPOEnvConfig = field(default_factory=PPOEnvConfig)
    """The PPO environment (its ``seed`` is replaced by :attr:`seed`)."""
    iterations: int = 500
    """PPO iterations after the critic warm-up."""
    critic_warmup_iterations: int = 20
    """Iterations that train the critic only (actor frozen); 0 skips the warm-up."""
    critic_warmup_learning_rate: float = 1e-3
    """Adam learning rate during the critic warm-up."""
    num_steps_per_env: int = 24
    """Rollout length per env and iteration [policy ticks]."""
    init_std: float = 0.15
    """Initial std of the Gaussian action distribution (normalized action units)."""
    learning_rate: float = 1e-4
    """Initial Adam learning rate of the PPO iterations."""
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    """rsl-rl's KL-adaptive learning rate, or fixed."""
    desired_kl: float = 0.01
    """Target KL divergence of the adaptive schedule."""
    num_learning_epochs: int = 5
    """PPO epochs per rollout."""
    num_mini_batches: int = 4
    """Mini-batches per epoch."""
    clip_param: float = 0.2
    """PPO clip range of the ratio (and of the value function)."""
    gamma: float = 0.99
    """Discount factor."""
    lam: float = 0.95
    """GAE lambda."""
    value_loss_coef: float = 1.0
    """Weight of the value loss."""
    entropy_coef: float = 0.0
    """Weight of the entropy bonus (0: no push to widen the small initial std)."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip."""
    critic_hidden_dims: tuple[int, ...] = (256, 256, 128)
    """Hidden sizes of the critic MLP (ELU)."""
    update_actor_normalizer: bool = False
    """Keep updating the actor's observation normalizer from rollouts (see module doc)."""
    seed: int = 0
    """Seeds torch and the environment."""
    device: str = "cpu"
    """Torch device of the networks and rollout storage: ``cpu`` or ``cuda[:N]``."""
    run_dir: Path | None = None
    """Run folder (config, checkpoints, metrics, final policy); None writes nothing."""
    save_interval: int = 50
    """rsl-rl checkpoint every this many iterations (with ``run_dir``)."""
    progress: bool = False
    """Show a progress bar."""

    def __post_init__(self) -> None:
        if not isinstance(self.env, PPOEnvConfig):
            raise ValueError(f"env must be a PPOEnvConfig; got {type(self.env).__name__}")
        ints = {
            "iterations": 1,
            "critic_warmup_iterations": 0,
            "num_steps_per_env": 1,
            "seed": 0,
            "save_interval": 1,
        }
        for name, low in ints.items():
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}; got {v!r}")
        for name in ("critic_warmup_learning_rate", "init_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0; got {v!r}")
        check_ppo_params(self)
        dims = self.critic_hidden_dims
        if not dims or any(not isinstance(d, int) or d < 1 for d in dims):
            raise ValueError(f"critic_hidden_dims must be positive integers; got {dims!r}")
        if not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ValueError(f"device must be 'cpu' or 'cuda[:N]'; got {self.device!r}")
        batch = self.env.num_envs * self.num_steps_per_env
        if batch < self.num_mini_batches:
            raise ValueError(
                f"num_mini_batches must be <= env.num_envs * num_steps_per_env ({batch}); "
                f"got {self.num_mini_batches}"
            )

    def to_dict(self) -> dict:
        """Return the config as JSON-friendly data."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["env"] = self.env.to_dict()
        out["run_dir"] = None if self.run_dir is None else str(self.run_dir)
        return out


def make_train_cfg(cfg: PPOFinetuneConfig, policy: LocomotionPolicy) -> dict:
    """Return rsl-rl 5.5.1's ``train_cfg`` for standard PPO with ``policy``'s actor size."""
    return {
        "seed": cfg.seed,
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "logger": {"class_name": f"{__name__}:JsonlLogWriter"},
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": ppo_algorithm_cfg(cfg, ALGORITHM_CLASS, use_clipped_value_loss=True),
        "actor": {
            "class_name": ACTOR_CLASS,
            "hidden_dims": list(policy.hidden_dims),
            "activation": "elu",
            "obs_normalization": True,
            "distribution_cfg": {
                "class_name": DISTRIBUTION_CLASS,
                "init_std": cfg.init_std,
                "std_type": "scalar",
            },
        },
        "critic": {
            "class_name": ACTOR_CLASS,
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": "elu",
            "obs_normalization": True,
        },
    }


class JsonlLogWriter(LogWriter):
    """rsl-rl log writer: one JSON object of all scalars per iteration, appended to a file.

    Args:
        log_dir: the run folder; the file is ``metrics.jsonl`` in it.
    """

    def __init__(self, log_dir: str) -> None:
        self.path = Path(log_dir) / "metrics.jsonl"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._row: dict = {}

    def add_scalar(self, tag: str, scalar_value: float, global_step: int) -> None:
        """Collect ``tag`` for iteration ``global_step`` (``.../time`` duplicates skipped)."""
        if tag.endswith("/time"):
            return
        if self._row and self._row["iteration"] != global_step:
            self._flush()
        self._row["iteration"] = int(global_step)
        self._row[tag] = float(scalar_value)

    def stop(self) -> None:
        """Write the last iteration's row."""
        self._flush()

    def _flush(self) -> None:
        if self._row:
            with self.path.open("a") as f:
                f.write(json.dumps(self._row) + "\n")
        self._row = {}


def copy_policy_into_actor(policy: LocomotionPolicy, actor: torch.nn.Module) -> None:
    """Load ``policy``'s ``obs_normalizer`` and ``mlp`` weights into an rsl-rl ``MLPModel``."""
    actor.obs_normalizer.load_state_dict(policy.obs_normalizer.state_dict())
    actor.mlp.load_state_dict(policy.mlp.state_dict())


def policy_from_actor(actor: torch.nn.Module, like: LocomotionPolicy) -> LocomotionPolicy:
    """Return a :class:`LocomotionPolicy` shaped like ``like`` with ``actor``'s weights."""
    out = LocomotionPolicy(
        like.variant, like.hidden_dims, like.gains, like.physics_dt, like.control_dt
    )
    out.obs_normalizer.load_state_dict(
        {k: v.cpu() for k, v in actor.obs_normalizer.state_dict().items()}
    )
    out.mlp.load_state_dict({k: v.cpu() for k, v in actor.mlp.state_dict().items()})
    out.eval()
    return out


def _set_learning_rate(alg, lr: float) -> None:
    alg.learning_rate = lr
    for group in alg.optimizer.param_groups:
        group["lr"] = lr


def build_runner(
    policy: LocomotionPolicy, cfg: PPOFinetuneConfig
) -> tuple[HlcRunner, PPOLocomotionEnv]:
    """Return ``(runner, env)``: the rsl-rl runner with ``policy`` copied into its actor."""
    if policy.variant != "legs":
        raise ValueError(f"policy must be the 'legs' variant; got {policy.variant!r}")
    torch.manual_seed(cfg.seed)
    env_cfg = dataclasses.replace(cfg.env, seed=cfg.seed)
    env = PPOLocomotionEnv(env_cfg, policy=policy, device=cfg.device)
    log_dir = None if cfg.run_dir is None else str(cfg.run_dir)
    runner = HlcRunner(env, make_train_cfg(cfg, policy), log_dir, cfg.device, cfg.progress)
    actor = runner.alg.get_policy()
    copy_policy_into_actor(policy, actor)
    if not cfg.update_actor_normalizer:
        actor.obs_normalizer.until = int(actor.obs_normalizer.count)
    return runner, env


def finetune_ppo(policy: LocomotionPolicy, cfg: PPOFinetuneConfig) -> LocomotionPolicy:
    """Fine-tune ``policy`` (``legs`` variant) with PPO; return the new policy.

    See the module doc. ``policy`` itself is not changed.
    """
    if not isinstance(cfg, PPOFinetuneConfig):
        raise ValueError(f"cfg must be a PPOFinetuneConfig; got {type(cfg).__name__}")
    t0 = time.perf_counter()
    if cfg.run_dir is not None:
        atomic_write_json(Path(cfg.run_dir) / "config.json", jsonable(cfg.to_dict()))
    runner, _ = build_runner(policy, cfg)
    alg = runner.alg
    actor = alg.get_policy()
    if cfg.critic_warmup_iterations:
        for p in actor.parameters():
            p.requires_grad_(False)
        _set_learning_rate(alg, cfg.critic_warmup_learning_rate)
        runner.learn(cfg.critic_warmup_iterations, init_at_random_ep_len=True)
        for p in actor.parameters():
            p.requires_grad_(True)
    _set_learning_rate(alg, cfg.learning_rate)
    runner.learn(cfg.iterations, init_at_random_ep_len=not cfg.critic_warmup_iterations)
    out = policy_from_actor(actor, policy)
    iters = cfg.critic_warmup_iterations + cfg.iterations
    out.provenance = {
        "trainer": "hlc.locomotion.finetune (rsl-rl PPO on mujoco.batch, from imitation)",
        "parent": dict(policy.provenance),
        "config": jsonable(cfg.to_dict()),
        "iterations": cfg.iterations,
        "critic_warmup_iterations": cfg.critic_warmup_iterations,
        "env_steps": iters * cfg.num_steps_per_env * cfg.env.num_envs,
        "action_std": actor.distribution.std_param.detach().cpu().tolist(),
        "wall_s": time.perf_counter() - t0,
    }
    if cfg.run_dir is not None:
        out.save(Path(cfg.run_dir) / "policy.pt")
    return out
