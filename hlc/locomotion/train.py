"""Train the learned low level: DAgger from wbc_qp's QP controller, then optionally PPO.

``hlc train-lowlevel``. With ``ppo_iterations`` > 0 the DAgger policy is then fine-tuned
with rsl-rl's PPO on ``mujoco.batch`` (:mod:`hlc.locomotion.finetune`); with
``init_checkpoint`` and ``rounds 0`` only that second stage runs.

Round 0 runs the expert alone (behaviour cloning data); each later round lets the
student act with probability ``1 - beta_r`` (``beta_r = beta_decay ** r``) while the
expert labels every state; after each round the policy is fitted to all data so far
(MSE on the normalized joint-target actions). The terrain curriculum raises the
heightfield/trimesh relief linearly from ``amplitude_start`` to ``amplitude_end`` over
the rounds. Data collection runs in ``workers`` processes (spawned, one torch thread
each). Each round writes, atomically, ``<run>/policy.pt`` (the latest policy),
``<run>/history.json`` and the resolved ``<run>/config.json``.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from hlc.io import atomic_write_json, jsonable
from hlc.locomotion.dagger import Batch, CollectConfig, collect
from hlc.locomotion.evaluate import Segment, random_segments, track
from hlc.locomotion.policy import LocomotionPolicy, load_policy


@dataclass(frozen=True)
class LowLevelTrainConfig:
    """Settings of ``hlc train-lowlevel``."""

    variant: Literal["legs", "full"] = "legs"
    """``legs``: RL legs, arm on wbc_qp's IK; ``full``: legs and arm from the policy."""
    rounds: int = 20
    """DAgger rounds (round 0: expert only); 0 with ``init_checkpoint``: PPO only."""
    init_checkpoint: str = ""
    """Start from this policy (a ``policy.pt``) instead of a new network."""
    ppo_iterations: int = 0
    """PPO fine-tuning iterations after DAgger (rsl-rl PPO on mujoco.batch,
    :mod:`hlc.locomotion.finetune`; ``legs`` variant only); 0: none."""
    ppo_envs: int = 128
    """Parallel simulations of the PPO stage (one ``mujoco.batch`` pool, ``workers``
    threads)."""
    ticks: int = 400
    """Policy ticks (50 Hz) per simulation per round."""
    envs_per_worker: int = 8
    """Simulations per worker process."""
    workers: int = 2
    """Data-collection processes."""
    beta_decay: float = 0.5
    """Expert-action probability in round r is ``beta_decay ** r``."""
    epochs: int = 15
    """Passes over the aggregated data after each round."""
    batch_size: int = 2048
    """Samples per gradient step."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    hidden_dims: tuple[int, ...] = (256, 256, 128)
    """Policy MLP hidden sizes."""
    amplitude_start: float = 0.0
    """Terrain relief of the first round in [m]."""
    amplitude_end: float = 0.06
    """Terrain relief of the last round in [m]."""
    push_force: float = 120.0
    """Largest push in [N] (0 disables pushes)."""
    seed: int = 0
    """Seeds collection (per worker and round) and the network's initialization."""
    run_dir: Path = Path("runs/lowlevel")
    """Output directory."""
    device: str = "cpu"
    """Torch device of the fitting step (collection runs on the CPU)."""

    def __post_init__(self) -> None:
        for name in ("rounds", "ticks", "envs_per_worker", "workers", "epochs", "batch_size"):
            value = getattr(self, name)
            low = 0 if name == "rounds" and self.init_checkpoint else 1
            if not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
        if self.init_checkpoint and not Path(self.init_checkpoint).is_file():
            raise ValueError(f"init_checkpoint: no file at {self.init_checkpoint}")
        if not isinstance(self.ppo_iterations, int) or self.ppo_iterations < 0:
            raise ValueError(f"ppo_iterations must be an integer >= 0; got {self.ppo_iterations!r}")
        if self.ppo_iterations and self.variant != "legs":
            raise ValueError("ppo_iterations: PPO fine-tuning supports the 'legs' variant only")
        if not isinstance(self.ppo_envs, int) or not 1 <= self.ppo_envs <= 4096:
            raise ValueError(f"ppo_envs must be an integer in [1, 4096]; got {self.ppo_envs!r}")
        if self.variant not in ("legs", "full"):
            raise ValueError(f"variant must be 'legs' or 'full'; got {self.variant!r}")
        if not 0.0 <= self.beta_decay <= 1.0:
            raise ValueError(f"beta_decay must be in [0, 1]; got {self.beta_decay}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be > 0; got {self.learning_rate}")
        for name in ("amplitude_start", "amplitude_end"):
            if not 0.0 <= getattr(self, name) <= 0.2:
                raise ValueError(f"{name} must be in [0, 0.2] m; got {getattr(self, name)}")
        if not 0.0 <= self.push_force <= 500.0:
            raise ValueError(f"push_force must be in [0, 500] N; got {self.push_force}")
        if not self.device.startswith(("cpu", "cuda")):
            raise ValueError(f"device must be 'cpu' or 'cuda[:N]'; got {self.device!r}")
        if self.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError("device is 'cuda' but torch sees no CUDA device")


def _fit(
    policy: LocomotionPolicy, obs: np.ndarray, act: np.ndarray, cfg: LowLevelTrainConfig, rng
) -> float:
    """Fit ``policy`` to the data for ``cfg.epochs``; return the last epoch's mean loss."""
    dev = torch.device(cfg.device)
    policy.to(dev).train()
    x = torch.as_tensor(obs, device=dev)
    y = torch.as_tensor(act, device=dev)
    opt = torch.optim.Adam(policy.mlp.parameters(), lr=cfg.learning_rate)
    n = x.shape[0]
    loss_sum = 0.0
    for _ in range(cfg.epochs):
        perm = torch.as_tensor(rng.permutation(n), device=dev)
        loss_sum, batches = 0.0, 0
        for i in range(0, n, cfg.batch_size):
            idx = perm[i : i + cfg.batch_size]
            loss = (policy.mlp(policy.obs_normalizer(x[idx])) - y[idx]).square().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss_sum += float(loss.detach())
            batches += 1
        loss_sum /= batches
    policy.to("cpu").eval()
    return loss_sum


def train_lowlevel(
    cfg: LowLevelTrainConfig, progress: bool = True, command: str = ""
) -> LocomotionPolicy:
    """Run DAgger as configured; return the final policy (also written to the run dir).

    After the last round the policy walks 5 s at 0.3 m/s on the plane and a seeded 30 s
    command sequence (:func:`hlc.locomotion.evaluate.track`); ``<run>/summary.json``
    holds those figures, the wall time and ``command`` (the command line, for
    provenance).
    """
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_json(run / "config.json", jsonable(dataclasses.asdict(cfg)))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    if cfg.init_checkpoint:
        policy = load_policy(cfg.init_checkpoint)
        if policy.variant != cfg.variant:
            raise ValueError(
                f"init_checkpoint is a {policy.variant!r} policy; variant is {cfg.variant!r}"
            )
    else:
        policy = LocomotionPolicy(cfg.variant, cfg.hidden_dims)
    history: list[dict] = []
    obs_all: list[np.ndarray] = []
    act_all: list[np.ndarray] = []
    t_start = time.perf_counter()
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(cfg.workers, mp_context=ctx) as pool:
        for r in range(cfg.rounds):
            t0 = time.perf_counter()
            beta = 1.0 if r == 0 else cfg.beta_decay**r
            frac = r / max(cfg.rounds - 1, 1)
            amp = cfg.amplitude_start + frac * (cfg.amplitude_end - cfg.amplitude_start)
            ccfg = CollectConfig(amplitude=round(amp, 4), push_force=(0.0, cfg.push_force))
            state = None if r == 0 else {k: v.clone() for k, v in policy.state_dict().items()}
            seeds = [cfg.seed * 100_003 + r * 1_009 + w for w in range(cfg.workers)]
            futures = [
                pool.submit(
                    collect, state, cfg.variant, beta, cfg.ticks, cfg.envs_per_worker, s, ccfg
                )
                for s in seeds
            ]
            batches: list[Batch] = [f.result() for f in futures]
            t_collect = time.perf_counter() - t0
            for b in batches:
                obs_all.append(b.obs)
                act_all.append(b.actions)
            obs = np.concatenate(obs_all)
            act = np.concatenate(act_all)
            if r == 0 and not cfg.init_checkpoint:  # statistics of the expert's data, frozen
                policy.obs_normalizer.train()
                policy.obs_normalizer.update(torch.as_tensor(obs))
            loss = _fit(policy, obs, act, cfg, rng)
            stud_s = sum(b.student_seconds for b in batches)
            falls = sum(b.falls for b in batches)
            seconds = sum(b.seconds for b in batches)
            n_err = sum(b.v_err_n for b in batches)
            row = {
                "round": r,
                "beta": beta,
                "amplitude": amp,
                "samples": int(obs.shape[0]),
                "loss": loss,
                "falls_per_100s": 100.0 * falls / seconds,
                "student_fraction": stud_s / seconds,
                "v_x_rmse": float(np.sqrt(sum(b.v_err_sq for b in batches) / max(n_err, 1))),
                "expert_qp_failures": sum(b.expert_failures for b in batches),
                "collect_s": t_collect,
                "samples_per_s": sum(b.obs.shape[0] for b in batches) / t_collect,
                "wall_s": time.perf_counter() - t_start,
            }
            history.append(row)
            policy.provenance = {
                "trainer": "hlc train-lowlevel (DAgger from wbc_qp)",
                "command": command,
                "config": jsonable(dataclasses.asdict(cfg)),
                "rounds_done": r + 1,
                "samples": int(obs.shape[0]),
                "wall_s": row["wall_s"],
            }
            policy.save(run / "policy.pt")
            atomic_write_json(run / "history.json", history)
            if progress:
                print(
                    f"round {r:2d} beta {beta:.3f} amp {amp:.3f} samples {obs.shape[0]:7d} "
                    f"loss {loss:.4f} falls/100s {row['falls_per_100s']:5.1f} "
                    f"vx_rmse {row['v_x_rmse']:.3f} ({row['samples_per_s']:.0f} samples/s, "
                    f"{row['wall_s'] / 60:.1f} min)",
                    flush=True,
                )
    ppo = None
    if cfg.ppo_iterations:
        policy, ppo = _ppo_stage(policy, cfg, run, command)
        policy.save(run / "policy.pt")
    summary = {
        "command": command,
        "ppo": ppo,
        "wall_s": time.perf_counter() - t_start,
        "samples": history[-1]["samples"] if history else 0,
        "walk_0.3": _walk_check(policy, [Segment(1.0), Segment(5.0, 0.3)]),
        "random_30s": _walk_check(policy, random_segments(cfg.seed, 30.0)),
    }
    atomic_write_json(run / "summary.json", summary)
    if progress:
        w = summary["walk_0.3"]
        print(f"walk 0.3 m/s: v_x RMSE {w['v_x_rmse']:.3f} m/s, falls {w['falls']}", flush=True)
    return policy


def _ppo_stage(
    policy: LocomotionPolicy, cfg: LowLevelTrainConfig, run: Path, command: str
) -> tuple[LocomotionPolicy, dict]:
    """Fine-tune with rsl-rl PPO on mujoco.batch (:func:`hlc.locomotion.finetune.finetune_ppo`)."""
    from hlc.locomotion.finetune import PPOFinetuneConfig, finetune_ppo
    from hlc.locomotion.ppo_env import PPOEnvConfig

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the physics pool has the cores; small networks
    try:
        t0 = time.perf_counter()
        pcfg = PPOFinetuneConfig(
            env=PPOEnvConfig(num_envs=cfg.ppo_envs, nthread=cfg.workers),
            iterations=cfg.ppo_iterations,
            run_dir=run / "ppo",
            save_interval=25,
            seed=cfg.seed,
            device=cfg.device,
        )
        dagger = dict(policy.provenance)
        out = finetune_ppo(policy, pcfg)
    finally:
        torch.set_num_threads(threads)
    out.provenance = {**out.provenance, "command": command, "dagger": dagger}
    info = {"iterations": cfg.ppo_iterations, "wall_s": time.perf_counter() - t0}
    return out, info


def _walk_check(policy: LocomotionPolicy, segments: list[Segment]) -> dict:
    from hlc.lowlevel.rl import RLLowLevel

    return track(RLLowLevel(policy=policy), segments)
